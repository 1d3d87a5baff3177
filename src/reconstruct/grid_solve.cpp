// The full-resolution solve straight from the pixel grid. full_grid_mesh's vertex and triangle
// arrays (and BlendingSolver's copy of them) are two thirds of the memory of a full-resolution
// solve, yet the grid is implicit in the image: here each row of the normal matrix and of the
// right-hand side is gathered from the (at most six) facets around its pixel, in increasing facet
// index, which is the order in which assemble_normal_matrix and assemble_rhs scatter them. Every
// sum therefore sees the same terms in the same order, and the heights are those of
// reconstruct_heights(full_grid_mesh(image, grid), params) bit for bit (tests/test_reconstruct.cpp
// checks it). Rows are independent, so they are built in parallel with the same result for any
// number of threads.

#include <algorithm>
#include <chrono>
#include <cmath>

#include "basrelief/reconstruct.h"
#include "basrelief/sampling.h"
#include "reconstruct/assembly.h"
#include "reconstruct/conjugate_gradients.h"
#include "reconstruct/multigrid.h"

namespace basrelief {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// The pixel grid as full_grid_mesh lays it out (its vertex order, triangle order and corner
// order), without its arrays. Vertices are named by pixel index r * w + c.
struct Grid {
  int w = 0, h = 0;
  bool rising = true;

  // Triangle t (0 or 1) of the quad whose upper-left pixel is (c, r).
  void triangle(int c, int r, int t, int out[3]) const {
    const int a = r * w + c, b = a + 1, d = a + w, e = d + 1;
    if (rising) {
      if (t == 0)
        out[0] = a, out[1] = d, out[2] = b;
      else
        out[0] = b, out[1] = d, out[2] = e;
    } else {
      if (t == 0)
        out[0] = a, out[1] = d, out[2] = e;
      else
        out[0] = a, out[1] = e, out[2] = b;
    }
  }

  [[nodiscard]] Eigen::Matrix<double, 3, 2> corners(const int tri[3]) const {
    Eigen::Matrix<double, 3, 2> p;
    for (int k = 0; k < 3; ++k) {
      const int c = tri[k] % w, r = tri[k] / w;
      p.row(k) << c + 0.5, h - r - 0.5;  // as full_grid_mesh writes them
    }
    return p;
  }

  // Calls visit(tri, k) for each facet containing pixel u (u = tri[k]), in increasing facet index.
  template <class Visit>
  void for_each_facet(int u, Visit&& visit) const {
    const int c = u % w, r = u / w;
    for (int qr = r - 1; qr <= r; ++qr)
      for (int qc = c - 1; qc <= c; ++qc) {
        if (qc < 0 || qr < 0 || qc >= w - 1 || qr >= h - 1) continue;
        for (int t = 0; t < 2; ++t) {
          int tri[3];
          triangle(qc, qr, t, tri);
          for (int k = 0; k < 3; ++k)
            if (tri[k] == u) visit(tri, k);
        }
      }
  }
};

// One row under construction: at most seven entries (the pixel and its six neighbours).
struct Row {
  int columns[7];
  double values[7];
  int size = 0;
  double& at(int column) {
    for (int i = 0; i < size; ++i)
      if (columns[i] == column) return values[i];
    columns[size] = column;
    values[size] = 0.0;
    return values[size++];
  }
  void sort() {
    for (int i = 1; i < size; ++i)
      for (int j = i; j > 0 && columns[j] < columns[j - 1]; --j) {
        std::swap(columns[j], columns[j - 1]);
        std::swap(values[j], values[j - 1]);
      }
  }
};

// The mesh route, for what the grid route does not cover (direct or DCT solves, small systems,
// a cut-out too sparse for the lattice): heights of the mesh's vertices put at their pixels.
Eigen::VectorXd through_mesh(const NormalImage& image, const ReliefParams& params,
                             const GridMeshOptions& grid, SolveReport* report) {
  const PlanarMesh mesh = full_grid_mesh(image, grid);
  const Eigen::VectorXd z = reconstruct_heights(mesh, params, report);
  Eigen::VectorXd heights = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(image.pixel_count()));
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v) {
    const int c = static_cast<int>(std::floor(mesh.vertices(v, 0)));
    const int r = static_cast<int>(std::floor(image.height - mesh.vertices(v, 1)));
    heights[static_cast<Eigen::Index>(r) * image.width + c] = z[v];
  }
  return heights;
}

}  // namespace

Eigen::VectorXd reconstruct_grid_heights(const NormalImage& image, const ReliefParams& params,
                                         const GridMeshOptions& options, SolveReport* report,
                                         const ProgressCallback& progress) {
  const int w = image.width, h = image.height;
  if (w < 2 || h < 2) throw InvalidInputError("the image must be at least 2 x 2 pixels");
  if (image.normals.size() != image.pixel_count() || image.foreground.size() != image.pixel_count())
    throw InvalidInputError("the normal image's normals do not match its size");
  if (!(params.max_slope > 0)) throw InvalidInputError("the slope limit must be > 0");
  if (!(params.beta >= 0)) throw InvalidInputError("beta must be >= 0");
  const std::uint8_t* fg = image.foreground.data();
  const std::size_t pixels = image.pixel_count();
  const Grid grid{w, h, options.diagonal == GridDiagonal::Rising};

  // The free vertices are the object's pixels, in pixel order as in the mesh (cut out or not).
  auto t = Clock::now();
  detail::NormalMatrix a;
  a.vertex_to_free.assign(pixels, -1);
  for (std::size_t i = 0; i < pixels; ++i)
    if (fg[i]) {
      a.vertex_to_free[i] = static_cast<int>(a.free_to_vertex.size());
      a.free_to_vertex.push_back(static_cast<int>(i));
    }
  const int n = a.size = static_cast<int>(a.free_to_vertex.size());
  if (n == 0) throw InvalidInputError("the image has no foreground pixels");

  // The lattice lattice_layout finds on the mesh's vertices: the whole image for a plaque; for a
  // cut-out, the bounding box of the pixels its kept facets touch (rows counted from the bottom).
  int vertices = static_cast<int>(pixels), lattice_w = w, lattice_h = h, c0 = 0, r1 = h - 1;
  if (options.cutout) {
    std::vector<std::uint8_t> kept(pixels, 0);
    for (int r = 0; r + 1 < h; ++r)
      for (int c = 0; c + 1 < w; ++c)
        for (int tt = 0; tt < 2; ++tt) {
          int tri[3];
          grid.triangle(c, r, tt, tri);
          if (fg[tri[0]] || fg[tri[1]] || fg[tri[2]])
            kept[tri[0]] = kept[tri[1]] = kept[tri[2]] = 1;
        }
    int cmin = w, cmax = -1, rmin = h, rmax = -1;
    vertices = 0;
    for (int r = 0; r < h; ++r)
      for (int c = 0; c < w; ++c)
        if (kept[static_cast<std::size_t>(r) * w + c]) {
          ++vertices;
          cmin = std::min(cmin, c), cmax = std::max(cmax, c);
          rmin = std::min(rmin, r), rmax = std::max(rmax, r);
        }
    lattice_w = cmax - cmin + 1;
    lattice_h = rmax - rmin + 1;
    c0 = cmin;
    r1 = rmax;
  }
  const bool lattice = static_cast<double>(lattice_w) * lattice_h <= 4.0 * vertices + 64;
  const bool multigrid =
      lattice && (params.solver == SolverKind::Multigrid ||
                  (params.solver == SolverKind::Auto && n >= detail::kDirectBelow));
  if (!multigrid) return through_mesh(image, params, options, report);

  // Rows: pattern and size first, then the values, each row gathered from its facets.
  std::vector<double> area(static_cast<std::size_t>(n), 0.0);
  a.row_start.assign(static_cast<std::size_t>(n) + 1, 0);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    Row row;
    row.at(i);
    grid.for_each_facet(a.free_to_vertex[i], [&](const int tri[3], int) {
      for (int j = 0; j < 3; ++j)
        if (a.vertex_to_free[tri[j]] >= 0) row.at(a.vertex_to_free[tri[j]]);
    });
    a.row_start[i + 1] = row.size;
  }
  for (int i = 0; i < n; ++i) a.row_start[i + 1] += a.row_start[i];
  a.columns.resize(static_cast<std::size_t>(a.row_start[n]));
  a.values.resize(a.columns.size());
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    Row row;
    row.at(i);
    double vertex_area = 0;
    grid.for_each_facet(a.free_to_vertex[i], [&](const int tri[3], int k) {
      const Eigen::Matrix<double, 3, 2> p = grid.corners(tri);
      const detail::FacetTerms terms = detail::facet_terms(p, params.energy);
      for (int j = 0; j < 3; ++j)
        if (a.vertex_to_free[tri[j]] >= 0) row.at(a.vertex_to_free[tri[j]]) += terms.K(k, j);
      const Eigen::Vector2d e1 = p.row(1) - p.row(0), e2 = p.row(2) - p.row(0);
      vertex_area += std::abs(e1.x() * e2.y() - e1.y() * e2.x()) / 6.0;  // as vertex_areas
    });
    area[static_cast<std::size_t>(i)] = vertex_area;
    if (params.beta != 0) row.at(i) += params.beta * vertex_area;
    row.sort();
    std::copy_n(row.columns, row.size, a.columns.begin() + a.row_start[i]);
    std::copy_n(row.values, row.size, a.values.begin() + a.row_start[i]);
  }
  SolveReport figures;
  figures.solver = "cg-multigrid";
  figures.unknowns = static_cast<std::size_t>(n);
  figures.nonzeros = a.nonzeros();
  figures.assemble_seconds = seconds_since(t);
  const bool gauge_free = params.beta == 0 && n == vertices;

  t = Clock::now();
  std::vector<int> site(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const int c = a.free_to_vertex[i] % w, r = a.free_to_vertex[i] / w;
    site[static_cast<std::size_t>(i)] = (r1 - r) * lattice_w + (c - c0);
  }
  const detail::CsrRows view{n, n, a.row_start.data(), a.columns.data(), a.values.data()};
  const detail::MultigridPreconditioner preconditioner(view, site, lattice_w, lattice_h);
  std::vector<int>().swap(site);
  figures.factor_seconds = seconds_since(t);

  t = Clock::now();
  Eigen::VectorXd b(n);
  const bool shift = params.beta != 0 && params.delta != 0;
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    double sum = 0;
    grid.for_each_facet(a.free_to_vertex[i], [&](const int tri[3], int k) {
      Eigen::Vector3d normal_sum = Eigen::Vector3d::Zero();
      for (int j = 0; j < 3; ++j) normal_sum += image.normals[tri[j]].cast<double>();
      const Eigen::Vector2d g = detail::clamped_slope(normal_sum, params.max_slope);
      const detail::FacetTerms terms = detail::facet_terms(grid.corners(tri), params.energy);
      const Eigen::Vector3d local = terms.C * g;
      sum += local[k];
    });
    if (shift) sum += params.beta * params.delta * area[static_cast<std::size_t>(i)];
    b[i] = sum;
  }
  if (gauge_free) b.array() -= b.mean();
  std::vector<double>().swap(area);  // neither is needed while CG runs
  std::vector<int>().swap(a.vertex_to_free);
  Eigen::VectorXd x = detail::conjugate_gradients(
      view,
      [&](const Eigen::VectorXd& r, Eigen::VectorXd& z) {
        preconditioner.apply(r, z);
        if (gauge_free) z.array() -= z.mean();
      },
      std::move(b), params.tolerance, params.max_iterations, progress, figures);
  if (!x.allFinite()) throw SolverError("the solve produced non-finite heights");
  if (gauge_free) x.array() -= x.minCoeff();
  Eigen::VectorXd heights = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(pixels));
  for (int i = 0; i < n; ++i) heights[a.free_to_vertex[i]] = x[i];
  figures.solve_seconds = seconds_since(t);
  if (report) *report = figures;
  return heights;
}

}  // namespace basrelief
