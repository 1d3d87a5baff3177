#include "reconstruct/assembly.h"

#include <algorithm>

namespace basrelief::detail {

FacetTerms facet_terms(const PlanarMesh& mesh, Eigen::Index f, Energy energy) {
  Eigen::Matrix<double, 3, 2> p;
  for (int k = 0; k < 3; ++k) p.row(k) = mesh.vertices.row(mesh.triangles(f, k));
  return facet_terms(p, energy);
}

Eigen::Vector2d clamped_slope(const Eigen::Vector3d& n, double max_slope) {
  // Vertex normals point toward the viewer (n_z > 0), so their average does too; the floor
  // only guards against degenerate input. |n| <= |n|_1, so when n_z clears twice the floor
  // taken with |n|_1 the floor cannot win and its square root is not needed (the same nz).
  const double l1 = std::abs(n.x()) + std::abs(n.y()) + std::abs(n.z());
  const double nz = n.z() > 2e-9 * l1 + 1e-300 ? n.z() : std::max(n.z(), 1e-9 * n.norm() + 1e-300);
  Eigen::Vector2d g(-n.x() / nz, -n.y() / nz);
  const double len = g.norm();
  if (len > max_slope) g *= max_slope / len;
  return g;
}

FacetTerms facet_terms(const Eigen::Matrix<double, 3, 2>& p, Energy energy) {
  FacetTerms t;
  if (energy == Energy::Paper) {
    // |R z - R p|^2 with R = I - 11^T/3 (Eq. 4-5); R p_i = g . (x_i - c) (METHOD.md stage 5).
    t.K = Eigen::Matrix3d::Identity() - Eigen::Matrix3d::Constant(1.0 / 3.0);
    const Eigen::RowVector2d c = p.colwise().mean();
    t.C = p.rowwise() - c;
  } else {
    // (4/3) A |G z - g|^2 with G the P1 gradient: grad phi_i = perp(p_{i+2} - p_{i+1}) / (2A).
    const Eigen::Vector2d e1 = p.row(1) - p.row(0), e2 = p.row(2) - p.row(0);
    const double twice_area = e1.x() * e2.y() - e1.y() * e2.x();
    if (!(std::abs(twice_area) > 0)) {
      t.K.setZero();
      t.C.setZero();
      return t;
    }
    Eigen::Matrix<double, 2, 3> g;
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector2d edge = p.row((i + 2) % 3) - p.row((i + 1) % 3);
      g.col(i) = Eigen::Vector2d(-edge.y(), edge.x()) / twice_area;
    }
    const double w = (4.0 / 3.0) * 0.5 * std::abs(twice_area);
    t.K = w * g.transpose() * g;
    t.C = w * g.transpose();
  }
  return t;
}

std::vector<double> vertex_areas(const PlanarMesh& mesh) {
  std::vector<double> area(static_cast<std::size_t>(mesh.vertices.rows()), 0.0);
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    const Eigen::Vector2d a = mesh.vertices.row(mesh.triangles(f, 0));
    const Eigen::Vector2d b = mesh.vertices.row(mesh.triangles(f, 1));
    const Eigen::Vector2d c = mesh.vertices.row(mesh.triangles(f, 2));
    const Eigen::Vector2d e1 = b - a, e2 = c - a;
    const double third = std::abs(e1.x() * e2.y() - e1.y() * e2.x()) / 6.0;
    for (int k = 0; k < 3; ++k) area[static_cast<std::size_t>(mesh.triangles(f, k))] += third;
  }
  return area;
}

NormalMatrix assemble_normal_matrix(const PlanarMesh& mesh, Energy energy, double beta) {
  NormalMatrix a;
  const std::size_t nv = static_cast<std::size_t>(mesh.vertices.rows());
  const Eigen::Index nf = mesh.triangles.rows();
  a.vertex_to_free.assign(nv, -1);
  for (std::size_t v = 0; v < nv; ++v) {
    if (!mesh.fixed[v]) {
      a.vertex_to_free[v] = static_cast<int>(a.free_to_vertex.size());
      a.free_to_vertex.push_back(static_cast<int>(v));
    }
  }
  a.size = static_cast<int>(a.free_to_vertex.size());
  a.area = vertex_areas(mesh);
  const int n = a.size;

  // Pattern: count (with repeats) the free neighbours each row receives, fill, then sort and
  // deduplicate each short row. In a block: the list with repeats (13 entries a row on the grid)
  // is freed before the values are allocated, which lowers the peak at full resolution.
  auto free_of = [&](Eigen::Index f, int k) { return a.vertex_to_free[mesh.triangles(f, k)]; };
  {
    std::vector<int> count(static_cast<std::size_t>(n) + 1, 1);  // 1 for the diagonal
    for (Eigen::Index f = 0; f < nf; ++f) {
      int fr[3], m = 0;
      for (int k = 0; k < 3; ++k)
        if ((fr[m] = free_of(f, k)) >= 0) ++m;
      for (int i = 0; i < m; ++i) count[fr[i]] += m - 1;
    }
    std::vector<int> start(static_cast<std::size_t>(n) + 1, 0);
    for (int i = 0; i < n; ++i) start[i + 1] = start[i] + count[i];
    std::vector<int> raw(static_cast<std::size_t>(start[n]));
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (int i = 0; i < n; ++i) raw[fill[i]++] = i;
    for (Eigen::Index f = 0; f < nf; ++f) {
      int fr[3], m = 0;
      for (int k = 0; k < 3; ++k)
        if ((fr[m] = free_of(f, k)) >= 0) ++m;
      for (int i = 0; i < m; ++i)
        for (int j = 0; j < m; ++j)
          if (i != j) raw[fill[fr[i]]++] = fr[j];
    }
    std::vector<int> unique_count(static_cast<std::size_t>(n));
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      auto first = raw.begin() + start[i], last = raw.begin() + start[i + 1];
      std::sort(first, last);
      unique_count[i] = static_cast<int>(std::unique(first, last) - first);
    }
    a.row_start.assign(static_cast<std::size_t>(n) + 1, 0);
    for (int i = 0; i < n; ++i) a.row_start[i + 1] = a.row_start[i] + unique_count[i];
    a.columns.resize(static_cast<std::size_t>(a.row_start[n]));
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i)
      std::copy_n(raw.begin() + start[i], unique_count[i], a.columns.begin() + a.row_start[i]);
  }
  a.values.assign(a.columns.size(), 0.0);

  auto slot = [&](int row, int col) -> double& {
    const auto first = a.columns.begin() + a.row_start[row];
    const auto last = a.columns.begin() + a.row_start[row + 1];
    return a
        .values[static_cast<std::size_t>(std::lower_bound(first, last, col) - a.columns.begin())];
  };
  for (Eigen::Index f = 0; f < nf; ++f) {
    const int fr[3] = {free_of(f, 0), free_of(f, 1), free_of(f, 2)};
    if (fr[0] < 0 && fr[1] < 0 && fr[2] < 0) continue;
    const FacetTerms t = facet_terms(mesh, f, energy);
    for (int i = 0; i < 3; ++i) {
      if (fr[i] < 0) continue;
      for (int j = 0; j < 3; ++j)
        if (fr[j] >= 0) slot(fr[i], fr[j]) += t.K(i, j);
    }
  }
  if (beta != 0)
    for (int i = 0; i < n; ++i)
      slot(i, i) += beta * a.area[static_cast<std::size_t>(a.free_to_vertex[i])];
  return a;
}

Eigen::VectorXd assemble_rhs(const NormalMatrix& system, const PlanarMesh& mesh, Energy energy,
                             const Points2& facet_slopes, double beta, double delta) {
  Eigen::VectorXd b = Eigen::VectorXd::Zero(system.size);
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    const int fr[3] = {system.vertex_to_free[mesh.triangles(f, 0)],
                       system.vertex_to_free[mesh.triangles(f, 1)],
                       system.vertex_to_free[mesh.triangles(f, 2)]};
    if (fr[0] < 0 && fr[1] < 0 && fr[2] < 0) continue;
    const FacetTerms t = facet_terms(mesh, f, energy);
    const Eigen::Vector3d local = t.C * facet_slopes.row(f).transpose();
    for (int k = 0; k < 3; ++k)
      if (fr[k] >= 0) b[fr[k]] += local[k];
  }
  if (beta != 0 && delta != 0)
    for (int i = 0; i < system.size; ++i)
      b[i] += beta * delta * system.area[static_cast<std::size_t>(system.free_to_vertex[i])];
  return b;
}

void multiply(const NormalMatrix& a, const Eigen::VectorXd& x, Eigen::VectorXd& y) {
  y.resize(a.size);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < a.size; ++i) {
    double s = 0;
    for (int k = a.row_start[i]; k < a.row_start[i + 1]; ++k) s += a.values[k] * x[a.columns[k]];
    y[i] = s;
  }
}

}  // namespace basrelief::detail
