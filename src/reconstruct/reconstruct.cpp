#include "basrelief/reconstruct.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "reconstruct/assembly.h"

namespace basrelief {

namespace {

// Facet f's slope from the average of its vertex normals, clamped.
Eigen::Vector2d vertex_slope(const PlanarMesh& mesh, Eigen::Index f, double max_slope) {
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  for (int k = 0; k < 3; ++k) n += mesh.normals.row(mesh.triangles(f, k)).transpose();
  return detail::clamped_slope(n, max_slope);  // as the mesh-free grid solve takes it
}

// The grid quads (by their upper-left pixel) facet f's pixel target reads: columns c0..c1 and
// rows r0..r1, so pixels c0..c1 + 1 by r0..r1 + 1. Empty (c0 > c1) for a degenerate facet.
struct QuadRange {
  int c0 = 0, c1 = -1, r0 = 0, r1 = -1;
};

QuadRange quad_range(const PlanarMesh& mesh, Eigen::Index f, int w, int h) {
  Eigen::Vector2d p[3];
  for (int k = 0; k < 3; ++k) p[k] = mesh.vertices.row(mesh.triangles(f, k)).transpose();
  const double xmin = std::min({p[0].x(), p[1].x(), p[2].x()}),
               xmax = std::max({p[0].x(), p[1].x(), p[2].x()}),
               ymin = std::min({p[0].y(), p[1].y(), p[2].y()}),
               ymax = std::max({p[0].y(), p[1].y(), p[2].y()});
  // Quads of the grid by their upper-left pixel (c, r); its centre is x = c + 0.5,
  // y = h - r - 0.5, the quad spans [x, x + 1] by [y - 1, y].
  QuadRange q;
  q.c0 = std::max(0, static_cast<int>(std::floor(xmin - 1.5)));
  q.c1 = std::min(w - 2, static_cast<int>(std::ceil(xmax - 0.5)));
  q.r0 = std::max(0, static_cast<int>(std::floor(h - 0.5 - ymax)));
  q.r1 = std::min(h - 2, static_cast<int>(std::ceil(h + 0.5 - ymin)));
  return q;
}

// Facet f's target as FacetTarget::Pixels defines it (see facet_target_slopes).
Eigen::Vector2d pixel_slope(const PlanarMesh& mesh, Eigen::Index f, const NormalImage& image,
                            double max_slope) {
  const int w = image.width, h = image.height;
  auto slope_of = [&](const Eigen::Vector3f& a, const Eigen::Vector3f& b,
                      const Eigen::Vector3f& c) {
    const Eigen::Vector3d n = a.cast<double>() + b.cast<double>() + c.cast<double>();
    const double nz = std::max(n.z(), 1e-9 * n.norm() + 1e-300);
    Eigen::Vector2d g(-n.x() / nz, -n.y() / nz);
    const double len = g.norm();
    if (len > max_slope) g *= max_slope / len;
    return g;
  };
  const Eigen::Vector2d fallback = vertex_slope(mesh, f, max_slope);
  Eigen::Vector2d p[3];
  for (int k = 0; k < 3; ++k) p[k] = mesh.vertices.row(mesh.triangles(f, k)).transpose();
  const double area2 =
      (p[1] - p[0]).x() * (p[2] - p[0]).y() - (p[1] - p[0]).y() * (p[2] - p[0]).x();
  if (!(std::abs(area2) > 0)) return fallback;
  auto inside = [&](const Eigen::Vector2d& q) {
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector2d a = p[k], b = p[(k + 1) % 3];
      const double e = (b - a).x() * (q - a).y() - (b - a).y() * (q - a).x();
      if (e * area2 < 0) return false;
    }
    return true;
  };
  const QuadRange q = quad_range(mesh, f, w, h);
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  int count = 0;
  for (int r = q.r0; r <= q.r1; ++r)
    for (int c = q.c0; c <= q.c1; ++c) {
      const double x = c + 0.5, y = h - r - 1.5;  // the quad's lower-left corner
      const Eigen::Vector3f &ul = image.normals[image.index(c, r)],
                            &ur = image.normals[image.index(c + 1, r)],
                            &ll = image.normals[image.index(c, r + 1)],
                            &lr = image.normals[image.index(c + 1, r + 1)];
      // The rising diagonal (lower-left to upper-right) splits the quad, as full_grid_mesh does.
      if (inside({x + 2.0 / 3, y + 1.0 / 3})) {
        sum += slope_of(ll, lr, ur);
        ++count;
      }
      if (inside({x + 1.0 / 3, y + 2.0 / 3})) {
        sum += slope_of(ll, ur, ul);
        ++count;
      }
    }
  return count > 0 ? Eigen::Vector2d(sum / count) : fallback;
}

void require_slope_inputs(const NormalImage& image, double max_slope) {
  if (!(max_slope > 0)) throw InvalidInputError("the slope limit must be > 0");
  if (image.normals.size() != image.pixel_count())
    throw InvalidInputError("the normal image's normals do not match its size");
}

Points3 lifted_vertices(const Points2& vertices, const Eigen::VectorXd& heights) {
  if (heights.size() != vertices.rows())
    throw InvalidInputError("heights do not match the mesh's vertices");
  Points3 lifted(vertices.rows(), 3);
  lifted.leftCols<2>() = vertices;
  lifted.col(2) = heights;
  return lifted;
}

}  // namespace

Points2 facet_target_slopes(const PlanarMesh& mesh, double max_slope) {
  if (!(max_slope > 0)) throw InvalidInputError("the slope limit must be > 0");
  Points2 slopes(mesh.triangles.rows(), 2);
#pragma omp parallel for schedule(static)
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f)
    slopes.row(f) = vertex_slope(mesh, f, max_slope).transpose();
  return slopes;
}

Points2 facet_target_slopes(const PlanarMesh& mesh, const NormalImage& image, double max_slope) {
  require_slope_inputs(image, max_slope);
  Points2 slopes(mesh.triangles.rows(), 2);
#pragma omp parallel for schedule(dynamic, 256)
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f)
    slopes.row(f) = pixel_slope(mesh, f, image, max_slope).transpose();
  return slopes;
}

void update_facet_target_slopes(Points2& slopes, const PlanarMesh& mesh, const NormalImage& image,
                                double max_slope, int col0, int row0, int col1, int row1) {
  require_slope_inputs(image, max_slope);
  if (slopes.rows() != mesh.triangles.rows())
    throw InvalidInputError("the slopes do not match the mesh's facets");
  if (col0 >= col1 || row0 >= row1) return;
  const int w = image.width, h = image.height;
#pragma omp parallel for schedule(dynamic, 1024)
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    const QuadRange q = quad_range(mesh, f, w, h);
    // Pixels read: quads' columns c0..c1 + 1 and rows r0..r1 + 1; the vertex fallback reads the
    // vertices' normals, sampled from pixels within a pixel of them, inside that range too.
    const bool touched =
        q.c0 <= q.c1 ? q.c0 - 1 < col1 && q.c1 + 2 >= col0 && q.r0 - 1 < row1 && q.r1 + 2 >= row0
                     : true;
    if (touched) slopes.row(f) = pixel_slope(mesh, f, image, max_slope).transpose();
  }
}

Eigen::VectorXd reconstruct_heights(const PlanarMesh& mesh, const ReliefParams& params,
                                    SolveReport* report) {
  BlendingSolver solver(mesh, params);
  Eigen::VectorXd heights = solver.solve(facet_target_slopes(mesh, params.max_slope), params.delta);
  if (report) *report = solver.report();
  return heights;
}

ReliefMesh lift(const PlanarMesh& mesh, const Eigen::VectorXd& heights) {
  return {lifted_vertices(mesh.vertices, heights), mesh.triangles};
}

ReliefMesh lift(PlanarMesh&& mesh, const Eigen::VectorXd& heights) {
  PlanarMesh taken = std::move(mesh);
  mesh = PlanarMesh();  // a moved-from mesh is empty, as the caller is told
  taken.normals = Points3();
  std::vector<std::uint8_t>().swap(taken.fixed);
  Points3 vertices = lifted_vertices(taken.vertices, heights);
  taken.vertices = Points2();
  return {std::move(vertices), std::move(taken.triangles)};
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
