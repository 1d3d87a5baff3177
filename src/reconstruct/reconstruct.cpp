#include "basrelief/reconstruct.h"

#include <Eigen/LU>
#include <cmath>

#include "reconstruct/assembly.h"

namespace basrelief {

Points2 facet_target_slopes(const PlanarMesh& mesh, double max_slope) {
  if (!(max_slope > 0)) throw InvalidInputError("the slope limit must be > 0");
  Points2 slopes(mesh.triangles.rows(), 2);
#pragma omp parallel for schedule(static)
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) n += mesh.normals.row(mesh.triangles(f, k)).transpose();
    // Vertex normals point toward the viewer (n_z > 0), so their average does too; the floor
    // only guards against degenerate input.
    const double nz = std::max(n.z(), 1e-9 * n.norm() + 1e-300);
    Eigen::Vector2d g(-n.x() / nz, -n.y() / nz);
    const double len = g.norm();
    if (len > max_slope) g *= max_slope / len;
    slopes.row(f) = g.transpose();
  }
  return slopes;
}

Eigen::VectorXd reconstruct_heights(const PlanarMesh& mesh, const ReliefParams& params,
                                    SolveReport* report) {
  BlendingSolver solver(mesh, params);
  Eigen::VectorXd heights = solver.solve(facet_target_slopes(mesh, params.max_slope), params.delta);
  if (report) *report = solver.report();
  return heights;
}

ReliefMesh lift(const PlanarMesh& mesh, const Eigen::VectorXd& heights) {
  if (heights.size() != mesh.vertices.rows())
    throw InvalidInputError("heights do not match the mesh's vertices");
  ReliefMesh relief;
  relief.vertices.resize(mesh.vertices.rows(), 3);
  relief.vertices.leftCols<2>() = mesh.vertices;
  relief.vertices.col(2) = heights;
  relief.triangles = mesh.triangles;
  return relief;
}

double blending_energy(const PlanarMesh& mesh, const ReliefParams& params,
                       const Eigen::VectorXd& heights) {
  // Written from the definitions (METHOD.md), independently of the assembly, so tests can check
  // that the solve minimises it.
  const Points2 slopes = facet_target_slopes(mesh, params.max_slope);
  double e = 0;
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    Eigen::Matrix<double, 3, 2> p;
    Eigen::Vector3d z;
    for (int k = 0; k < 3; ++k) {
      p.row(k) = mesh.vertices.row(mesh.triangles(f, k));
      z[k] = heights[mesh.triangles(f, k)];
    }
    const Eigen::Vector2d g = slopes.row(f).transpose();
    if (params.energy == Energy::Paper) {
      const Eigen::RowVector2d c = p.colwise().mean();
      const Eigen::Vector3d rp = (p.rowwise() - c) * g;
      const Eigen::Vector3d rz = z.array() - z.mean();
      e += (rz - rp).squaredNorm();
    } else {
      // Gradient of the linear interpolant from the two edge equations.
      Eigen::Matrix2d edges;
      edges.row(0) = p.row(1) - p.row(0);
      edges.row(1) = p.row(2) - p.row(0);
      const double area = 0.5 * std::abs(edges.determinant());
      if (area == 0) continue;
      const Eigen::Vector2d grad = edges.inverse() * Eigen::Vector2d(z[1] - z[0], z[2] - z[0]);
      e += (4.0 / 3.0) * area * (grad - g).squaredNorm();
    }
  }
  const std::vector<double> area = detail::vertex_areas(mesh);
  for (Eigen::Index v = 0; v < heights.size(); ++v)
    e += params.beta * area[static_cast<std::size_t>(v)] * std::pow(heights[v] - params.delta, 2);
  return e;
}

}  // namespace basrelief
