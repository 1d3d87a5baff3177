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
#include <cstdint>
#include <iterator>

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

  // Calls visit(tri, k, qc, qr, t) for each facet containing pixel u (u = tri[k]; triangle t of
  // the quad at (qc, qr)), in increasing facet index.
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
            if (tri[k] == u) visit(tri, k, qc, qr, t);
        }
      }
  }
};

// The facets' terms. Under the gradient energy they depend on the corners' differences only,
// which on the pixel grid are exact (+-1 or 0 for any c + 0.5 below 2^52): the two triangles of
// the first quad give every facet's terms bit for bit, and facet_terms, three quarters of the
// assembly's instructions at 1024 px (484M of 1.1G, callgrind), runs twice instead of six times
// a facet. The paper energy's C depends on the corners' mean, whose rounding varies with the
// position: computed per facet as before.
struct GridTerms {
  const Grid& grid;
  Energy energy;
  detail::FacetTerms shape[2];
  GridTerms(const Grid& g, Energy e) : grid(g), energy(e) {
    for (int t = 0; t < 2; ++t) {
      int tri[3];
      grid.triangle(0, 0, t, tri);
      shape[t] = detail::facet_terms(grid.corners(tri), energy);
    }
  }
  [[nodiscard]] bool shared() const { return energy == Energy::Gradient; }
  // Terms of the triangle tri (triangle t of its quad); scratch holds them when they are not
  // shared.
  const detail::FacetTerms& of(const int tri[3], int t, detail::FacetTerms& scratch) const {
    if (shared()) return shape[t];
    scratch = detail::facet_terms(grid.corners(tri), energy);
    return scratch;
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

// A pixel's row of the normal matrix and its facets, for one of the nine border classes (first,
// inner or last column, times the same for rows), with every neighbour taken as free.
struct Stencil {
  struct Facet {
    int dc, dr, t, k;  // quad (c + dc, r + dr), its triangle t, the pixel's corner k there
  };
  int size = 0;
  int offset[7] = {};  // pixel offsets, increasing
  double value[7] = {};
  int facets = 0;
  Facet facet[6] = {};  // in increasing facet index
  double area = 0;      // a third of the area of the facets around, as vertex_areas sums it
};

struct Stencils {
  const Grid& grid;
  detail::Divider by_width;
  Stencil classes[9];

  Stencils(const Grid& g, const GridTerms& terms, double beta) : grid(g), by_width(g.w) {
    for (int cc = 0; cc < 3; ++cc)
      for (int rc = 0; rc < 3; ++rc) {
        // A pixel of the class, if the image has one (no inner column when it is 2 wide).
        const int c = cc == 0 ? 0 : cc == 1 ? 1 : g.w - 1, r = rc == 0 ? 0 : rc == 1 ? 1 : g.h - 1;
        if ((cc == 1 && g.w < 3) || (rc == 1 && g.h < 3)) continue;
        const int u = r * g.w + c;
        Stencil& st = classes[cc * 3 + rc];
        Row row;  // the gather of the mesh route's order, as it was done for every pixel
        row.at(u);
        detail::FacetTerms scratch;
        g.for_each_facet(u, [&](const int tri[3], int k, int qc, int qr, int t) {
          const detail::FacetTerms& ft = terms.of(tri, t, scratch);
          for (int j = 0; j < 3; ++j) row.at(tri[j]) += ft.K(k, j);
          const Eigen::Matrix<double, 3, 2> p = g.corners(tri);
          const Eigen::Vector2d e1 = p.row(1) - p.row(0), e2 = p.row(2) - p.row(0);
          st.area += std::abs(e1.x() * e2.y() - e1.y() * e2.x()) / 6.0;
          st.facet[st.facets++] = {qc - c, qr - r, t, k};
        });
        if (beta != 0) row.at(u) += beta * st.area;
        row.sort();
        st.size = row.size;
        for (int e = 0; e < row.size; ++e) {
          st.offset[e] = row.columns[e] - u;
          st.value[e] = row.values[e];
        }
      }
  }

  [[nodiscard]] const Stencil& of(int u) const {
    const int r = by_width(u);
    return of(u - r * grid.w, r);
  }
  [[nodiscard]] const Stencil& of(int c, int r) const {
    const int cc = c == 0 ? 0 : c == grid.w - 1 ? 2 : 1, rc = r == 0 ? 0 : r == grid.h - 1 ? 2 : 1;
    return classes[cc * 3 + rc];
  }
};

}  // namespace

Eigen::VectorXd reconstruct_grid_heights(const NormalImage& image, const ReliefParams& params,
                                         const GridMeshOptions& options, SolveReport* report,
                                         const ProgressCallback& progress,
                                         const std::function<void()>& normals_read) {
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
  if (!multigrid) {
    Eigen::VectorXd heights = through_mesh(image, params, options, report);
    if (normals_read) normals_read();
    return heights;
  }

  // Rows. A row's entry (i, j) sums K over the facets holding both pixels, in facet order, and
  // its diagonal sums over every facet around i: the values depend on which facets exist (the
  // image's border) and not on which neighbours are free, which only decides which entries are
  // kept. So the rows of the nine border classes are gathered once as before, and each pixel's
  // row is its class's with the fixed neighbours left out: the same sums, without the per-pixel
  // gather that was 0.7G of the 1024 px run's 3.9G instructions (callgrind).
  const GridTerms facet_terms(grid, params.energy);
  const Stencils stencils(grid, facet_terms, params.beta);
  a.row_start.assign(static_cast<std::size_t>(n) + 1, 0);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    const int u = a.free_to_vertex[i];
    const Stencil& st = stencils.of(u);
    int size = 0;
    for (int e = 0; e < st.size; ++e) size += fg[u + st.offset[e]] ? 1 : 0;
    a.row_start[i + 1] = size;
  }
  for (int i = 0; i < n; ++i) a.row_start[i + 1] += a.row_start[i];
  // Each value is entry e of a class's stencil: stored as the code 7 * class + e (CsrRows).
  std::vector<double> table(std::size(stencils.classes) * 7, 0.0);
  for (std::size_t k = 0; k < std::size(stencils.classes); ++k)
    std::copy_n(stencils.classes[k].value, 7, table.begin() + static_cast<std::ptrdiff_t>(7 * k));
  std::vector<std::uint8_t> codes(static_cast<std::size_t>(a.row_start[n]));
  a.columns.resize(codes.size());
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    const int u = a.free_to_vertex[i];
    const Stencil& st = stencils.of(u);
    const int first_code = 7 * static_cast<int>(&st - stencils.classes);
    std::size_t at = static_cast<std::size_t>(a.row_start[i]);
    for (int e = 0; e < st.size; ++e) {
      const int v = u + st.offset[e];
      if (!fg[v]) continue;
      a.columns[at] = a.vertex_to_free[v];  // increasing with v: the row stays sorted
      codes[at++] = static_cast<std::uint8_t>(first_code + e);
    }
  }
  SolveReport figures;
  figures.solver = "cg-multigrid";
  figures.unknowns = static_cast<std::size_t>(n);
  figures.nonzeros = a.nonzeros();
  figures.assemble_seconds = seconds_since(t);
  const bool gauge_free = params.beta == 0 && n == vertices;

  // The right-hand side before the multigrid's set-up, the solve's peak: the normals and the
  // pixels' numbering are read for the last time here, and the caller can free the normals.
  t = Clock::now();
  Eigen::VectorXd b(n);
  const bool shift = params.beta != 0 && params.delta != 0;
  // Each facet's target slope once (it was once per corner, three times) into a band of quad
  // rows, then gathered per pixel as before: the same values summed in the same order. Only
  // facets with an object corner are needed (the others touch no row).
  constexpr int kBand = 16;
  const int bands = (h + kBand - 1) / kBand, quads_w = w - 1;
#pragma omp parallel
  {
    std::vector<Eigen::Vector2d> slope;
    detail::FacetTerms scratch;
#pragma omp for schedule(static)
    for (int band = 0; band < bands; ++band) {
      const int r0 = band * kBand, r_end = std::min(h, r0 + kBand);
      const int q0 = std::max(0, r0 - 1), q1 = std::min(h - 1, r_end);  // quad rows [q0, q1)
      slope.resize(static_cast<std::size_t>(q1 - q0) * quads_w * 2);
      for (int qr = q0; qr < q1; ++qr)
        for (int qc = 0; qc < quads_w; ++qc)
          for (int tt = 0; tt < 2; ++tt) {
            int tri[3];
            grid.triangle(qc, qr, tt, tri);
            if (!(fg[tri[0]] || fg[tri[1]] || fg[tri[2]])) continue;
            Eigen::Vector3d normal_sum = Eigen::Vector3d::Zero();
            for (int j = 0; j < 3; ++j) normal_sum += image.normals[tri[j]].cast<double>();
            slope[(static_cast<std::size_t>(qr - q0) * quads_w + qc) * 2 + tt] =
                detail::clamped_slope(normal_sum, params.max_slope);
          }
      for (int r = r0; r < r_end; ++r)
        for (int c = 0; c < w; ++c) {
          const int u = r * w + c, i = a.vertex_to_free[u];
          if (i < 0) continue;
          const Stencil& st = stencils.of(c, r);
          double sum = 0;
          for (int f = 0; f < st.facets; ++f) {
            const Stencil::Facet& facet = st.facet[f];
            const int qc = c + facet.dc, qr = r + facet.dr;
            const Eigen::Vector2d& g =
                slope[(static_cast<std::size_t>(qr - q0) * quads_w + qc) * 2 + facet.t];
            int tri[3] = {};
            if (!facet_terms.shared()) grid.triangle(qc, qr, facet.t, tri);
            const Eigen::Vector3d local = facet_terms.of(tri, facet.t, scratch).C * g;
            sum += local[facet.k];
          }
          if (shift) sum += params.beta * params.delta * st.area;
          b[i] = sum;
        }
    }
  }
  if (gauge_free) b.array() -= b.mean();
  std::vector<int>().swap(a.vertex_to_free);
  const double rhs_seconds = seconds_since(t);
  if (normals_read) normals_read();

  t = Clock::now();
  std::vector<int> site(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const int r = stencils.by_width(a.free_to_vertex[i]), c = a.free_to_vertex[i] - r * w;
    site[static_cast<std::size_t>(i)] = (r1 - r) * lattice_w + (c - c0);
  }
  detail::CsrRows view{n, n, a.row_start.data(), a.columns.data()};
  view.codes = codes.data();
  view.table = table.data();
  const detail::MultigridPreconditioner preconditioner(view, site, lattice_w, lattice_h);
  std::vector<int>().swap(site);
  figures.factor_seconds = seconds_since(t);

  t = Clock::now();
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
  figures.solve_seconds = rhs_seconds + seconds_since(t);
  if (report) *report = figures;
  return heights;
}

}  // namespace basrelief
