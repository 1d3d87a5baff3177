// Ji, Ma, Sun 2014, "Bas-Relief Modeling from Normal Images with Intuitive Styles", Ji-style: our
// reading of the paper as ../shared/paper/baselines.md section 3 reconstructs it (every step
// there is tagged [U]): clamped slopes, compression, layer and outline handling, a screened
// least-squares integration whose weight is the style, a target height.

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <unordered_map>

#include "basrelief/methods.h"
#include "basrelief/sampling.h"

namespace basrelief {

namespace {

void require(bool ok, const char* message, const char* parameter) {
  if (!ok) throw InvalidInputError(message, parameter);
}

bool finite_in(double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; }

// Union-find over the grid's vertices, to find the parts of the object no fixed vertex holds.
struct Components {
  std::vector<int> parent;
  explicit Components(int n) : parent(static_cast<std::size_t>(n)) {
    std::iota(parent.begin(), parent.end(), 0);
  }
  int find(int v) {
    while (parent[v] != v) v = parent[v] = parent[parent[v]];
    return v;
  }
  void join(int a, int b) {
    a = find(a);
    b = find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
};

// The gradient of the linear interpolant of z over a triangle of the plane.
Eigen::Vector2d p1_gradient(const Points2& xy, const Eigen::Vector3i& t, const Eigen::Vector3d& z) {
  const Eigen::Vector2d e1 = (xy.row(t[1]) - xy.row(t[0])).transpose();
  const Eigen::Vector2d e2 = (xy.row(t[2]) - xy.row(t[0])).transpose();
  Eigen::Matrix2d m;
  m << e1.transpose(), e2.transpose();
  return m.inverse() * Eigen::Vector2d(z[1] - z[0], z[2] - z[0]);
}

}  // namespace

void validate(const Ji2014Options& o) {
  require(finite_in(o.max_slope, 0, 1e6) && o.max_slope > 0,
          "the largest slope must be a number > 0 and <= 1e6", "ji.max_slope");
  require(finite_in(o.alpha, 0, 1e6), "the compression alpha must be a number >= 0 (0 = off)",
          "ji.alpha");
  require(finite_in(o.style, 0, 1), "the style must be a number from 0 (round) to 1 (flat)",
          "ji.style");
  require(finite_in(o.target_height, 0, 1e3),
          "the target height must be a fraction of the image's size >= 0 (0 = as integrated)",
          "ji.target_height");
  require(finite_in(o.outline_step, 0, 1e6), "the outline step must be a slope >= 0",
          "ji.outline_step");
  require(finite_in(o.layer_step, 0, 1e6), "the layer step must be a slope >= 0", "ji.layer_step");
  require(finite_in(o.tolerance, 0, 1) && o.tolerance > 0, "the tolerance must be in (0, 1]",
          "ji.tolerance");
  require(o.max_iterations > 0, "the iteration limit must be > 0", "ji.max_iterations");
}

Eigen::VectorXd ji2014(const NormalImage& image, const Ji2014Options& options,
                       SolveReport* report) {
  validate(options);
  const int w = image.width, h = image.height;
  if (w < 2 || h < 2) throw InvalidInputError("the normal image must be at least 2 x 2 pixels");
  const std::size_t n = image.pixel_count();
  if (image.normals.size() != n || image.foreground.size() != n)
    throw InvalidInputError("the normal image's normals or mask do not match its size");
  if (!options.layers.empty() && options.layers.size() != n)
    throw InvalidInputError("the layers have " + std::to_string(options.layers.size()) +
                                " labels but the normal image has " + std::to_string(w) + " x " +
                                std::to_string(h) + " pixels",
                            "ji.layers");
  const auto& fg = image.foreground;
  if (std::find(fg.begin(), fg.end(), 1) == fg.end())
    throw InvalidInputError("the normal image has no foreground pixels");

  // 1-2. Per pixel the slope of its normal (y up, METHOD.md), clamped, then compressed.
  std::vector<Eigen::Vector2d> slope(n, Eigen::Vector2d::Zero());
  const double a = options.alpha;
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t i = 0; i < static_cast<std::ptrdiff_t>(n); ++i) {
    if (!fg[i]) continue;
    const Eigen::Vector3d m = image.normals[i].cast<double>();
    Eigen::Vector2d g = -m.head<2>() / std::max(m.z(), 1e-12);
    const double g_norm = g.norm();
    if (!(g_norm > 0)) continue;
    const double clamped = std::min(g_norm, options.max_slope);
    const double magnitude = a > 0 ? std::log1p(a * clamped) / a : clamped;
    slope[i] = g * (magnitude / g_norm);
  }

  // 3. Facet targets on the plaque grid (vertex index = pixel index): inside a layer, the slopes
  // of the facet's legs; across a layer boundary or the outline, a fixed step along the mean
  // slope of its object pixels (the silhouette handling of the digest). With a free outline the
  // facets that touch the background go.
  PlanarMesh grid = full_grid_mesh(image);
  const bool free_outline = options.outline == Ji2014Outline::Free;
  const auto& layer = options.layers;
  std::vector<Eigen::Vector2d> targets;
  std::vector<Eigen::Index> kept;
  targets.reserve(static_cast<std::size_t>(grid.triangles.rows()));
  kept.reserve(static_cast<std::size_t>(grid.triangles.rows()));
  for (Eigen::Index f = 0; f < grid.triangles.rows(); ++f) {
    const Eigen::Vector3i t = grid.triangles.row(f);
    int object = 0;
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (int k = 0; k < 3; ++k)
      if (fg[t[k]]) {
        ++object;
        mean += slope[t[k]];
      }
    if (object == 0) {
      targets.emplace_back(0, 0);
      kept.push_back(f);
      continue;
    }
    mean /= object;
    const bool outline = object < 3;
    if (outline && free_outline) continue;
    const bool crossing =
        !outline && !layer.empty() && (layer[t[0]] != layer[t[1]] || layer[t[1]] != layer[t[2]]);
    if (outline || crossing) {
      const double step = outline ? options.outline_step : options.layer_step;
      const double norm = mean.norm();
      mean = norm > 0 ? Eigen::Vector2d(mean * (step / norm)) : Eigen::Vector2d::Zero();
    }
    if (!outline && !crossing) {
      // Inside a layer: along each of the facet's two axis-parallel legs the mean of its two
      // pixels' slopes (the trapezoid rule, exact for a quadratic along the leg); the mean of the
      // three pixels would mix rows into the x slope, an error that cancels between the two
      // triangles of a quad inside but not along the outline.
      for (int k = 0; k < 3; ++k) {
        const int p = t[k], q = t[(k + 1) % 3];
        const Eigen::Vector2d mid = 0.5 * (slope[p] + slope[q]);
        if (grid.vertices(p, 1) == grid.vertices(q, 1)) mean.x() = mid.x();
        if (grid.vertices(p, 0) == grid.vertices(q, 0)) mean.y() = mid.y();
      }
    }
    targets.push_back(mean);
    kept.push_back(f);
  }
  PlanarMesh mesh;
  mesh.vertices = std::move(grid.vertices);
  mesh.normals = std::move(grid.normals);
  mesh.fixed = std::move(grid.fixed);
  mesh.triangles.resize(static_cast<Eigen::Index>(kept.size()), 3);
  Points2 slopes(static_cast<Eigen::Index>(kept.size()), 2);
  for (std::size_t j = 0; j < kept.size(); ++j) {
    mesh.triangles.row(static_cast<Eigen::Index>(j)) = grid.triangles.row(kept[j]);
    slopes.row(static_cast<Eigen::Index>(j)) = targets[j].transpose();
  }
  if (mesh.triangles.rows() == 0)
    throw InvalidInputError("the object is too thin for the free outline: no facet lies inside it");

  // The parts of the object that no background vertex holds (all of them with a free outline)
  // are defined up to a constant: one pixel of each is pinned for the round solve, and each is
  // lifted afterwards so that its lowest pixel is 0.
  const int vertex_count = static_cast<int>(mesh.vertices.rows());
  Components parts(vertex_count);
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    parts.join(mesh.triangles(f, 0), mesh.triangles(f, 1));
    parts.join(mesh.triangles(f, 1), mesh.triangles(f, 2));
  }
  std::vector<int> part(static_cast<std::size_t>(vertex_count));
  std::vector<std::uint8_t> held(static_cast<std::size_t>(vertex_count), 0);
  for (int v = 0; v < vertex_count; ++v) {
    part[v] = parts.find(v);
    if (mesh.fixed[v]) held[part[v]] = 1;
  }
  // Object pixels in no kept facet (a free outline's one-pixel spurs) have no slope to follow.
  std::vector<std::uint8_t> in_facet(static_cast<std::size_t>(vertex_count), 0);
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k) in_facet[mesh.triangles(f, k)] = 1;
  // Pins are fixed flags of the round solve only (the mesh is not copied: it is 80 MB at 1024 px).
  std::vector<std::uint8_t> pinned(static_cast<std::size_t>(vertex_count), 0);
  std::vector<std::uint8_t> floating(static_cast<std::size_t>(vertex_count), 0);
  for (int v = 0; v < vertex_count; ++v) {
    if (!fg[v] || !in_facet[v]) {
      mesh.fixed[v] = 1;
      continue;
    }
    if (!held[part[v]]) {
      held[part[v]] = 1;
      pinned[v] = 1;
      floating[part[v]] = 1;
    }
  }
  // The floating parts (those a pin holds) are lifted after each solve.
  auto lift_floating = [&](Eigen::VectorXd& z) {
    std::vector<double> lowest(static_cast<std::size_t>(vertex_count),
                               std::numeric_limits<double>::infinity());
    for (int v = 0; v < vertex_count; ++v)
      if (!mesh.fixed[v] && floating[part[v]]) lowest[part[v]] = std::min(lowest[part[v]], z[v]);
    for (int v = 0; v < vertex_count; ++v)
      if (!mesh.fixed[v] && floating[part[v]]) z[v] -= lowest[part[v]];
  };

  // 4a. The round relief: least squares on the facet slopes (beta = 0).
  ReliefParams params;
  params.beta = 0;
  params.energy = Energy::Gradient;
  params.solver = options.solver;
  params.tolerance = options.tolerance;
  params.max_iterations = options.max_iterations;
  Eigen::VectorXd z;
  SolveReport round_report;
  {
    const std::vector<std::uint8_t> unpinned = mesh.fixed;
    for (int v = 0; v < vertex_count; ++v)
      if (pinned[v]) mesh.fixed[v] = 1;
    BlendingSolver solver(mesh, params);
    mesh.fixed = unpinned;
    z = solver.solve(slopes, 0.0);
    round_report = solver.report();
  }
  if (report) *report = round_report;
  lift_floating(z);

  // 4b. The style: screening toward each layer's plate, the mean of the round relief over it.
  // With u = z - P the energy is the blending energy of u for the slopes g - grad P and a pull
  // toward 0, which BlendingSolver solves as it is. The gradient energy weighs a pixel's slope
  // error by 4/3, so mu = 4 / (3 l^2) makes l the screening length of its Euler-Lagrange
  // equation.
  if (options.style > 0) {
    const double longer = std::max(w, h);
    const double length = std::pow(longer, 1.0 - options.style);
    std::unordered_map<std::uint32_t, std::pair<double, std::size_t>> sums;
    for (int v = 0; v < vertex_count; ++v) {
      if (mesh.fixed[v]) continue;
      auto& s = sums[layer.empty() ? 0u : layer[v]];
      s.first += z[v];
      ++s.second;
    }
    Eigen::VectorXd plate = Eigen::VectorXd::Zero(vertex_count);
    for (int v = 0; v < vertex_count; ++v) {
      if (mesh.fixed[v]) continue;
      const auto& s = sums[layer.empty() ? 0u : layer[v]];
      plate[v] = s.first / static_cast<double>(s.second);
    }
    Points2 screened = slopes;
    for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
      const Eigen::Vector3i t = mesh.triangles.row(f);
      const Eigen::Vector3d p(plate[t[0]], plate[t[1]], plate[t[2]]);
      if (p.isZero()) continue;
      screened.row(f) -= p1_gradient(mesh.vertices, t, p).transpose();
    }
    params.beta = 4.0 / (3.0 * length * length);
    BlendingSolver solver(mesh, params);
    z = solver.solve(screened, 0.0) + plate;
    if (report) {
      // The last solve's figures, with both solves' times.
      *report = solver.report();
      report->assemble_seconds += round_report.assemble_seconds;
      report->factor_seconds += round_report.factor_seconds;
      report->solve_seconds += round_report.solve_seconds;
    }
    lift_floating(z);
  }
  for (int v = 0; v < vertex_count; ++v)
    if (mesh.fixed[v]) z[v] = 0;

  // 5. The target height.
  if (options.target_height > 0) {
    const double top = z.maxCoeff();
    if (top > 0) z *= options.target_height * std::max(w, h) / top;
  }
  return z;
}

}  // namespace basrelief
