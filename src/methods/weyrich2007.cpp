// Weyrich, Deng, Barnes, Rusinkiewicz, Finkelstein 2007, "Digital Bas-Relief from 3D Scenes", as
// ../shared/paper/baselines.md section 1 digests it: gradients, silhouettes, attenuation, unsharp
// masking, Poisson integration.

#include <algorithm>
#include <cmath>

#include "basrelief/methods.h"
#include "basrelief/sampling.h"
#include "methods/masked_blur.h"

namespace basrelief {

namespace {

void require(bool ok, const char* message, const char* parameter) {
  if (!ok) throw InvalidInputError(message, parameter);
}

bool finite_in(double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; }

}  // namespace

void validate(const Weyrich2007Options& o) {
  require(finite_in(o.alpha, 0, 1e12) && o.alpha > 0, "alpha must be a number > 0",
          "weyrich.alpha");
  require(finite_in(o.tau, 0, 1e30) && o.tau > 0, "the silhouette threshold tau must be > 0",
          "weyrich.tau");
  require(finite_in(o.silhouette_step, 0, 1e30), "the silhouette step must be a number >= 0",
          "weyrich.silhouette_step");
  require(finite_in(o.unsharp_sigma, 0, 1e6), "the unsharp mask's sigma must be a number >= 0",
          "weyrich.unsharp_sigma");
  require(finite_in(o.unsharp_gain, 0, 1e6), "the unsharp mask's gain must be a number >= 0",
          "weyrich.unsharp_gain");
  require(finite_in(o.tolerance, 0, 1) && o.tolerance > 0, "the tolerance must be in (0, 1]",
          "weyrich.tolerance");
  require(o.max_iterations > 0, "the iteration limit must be > 0", "weyrich.max_iterations");
}

Eigen::VectorXd weyrich2007(const DepthImage& depth, const Weyrich2007Options& options,
                            SolveReport* report) {
  validate(options);
  const int w = depth.width, h = depth.height;
  if (w < 2 || h < 2) throw InvalidInputError("the depth image must be at least 2 x 2 pixels");
  if (depth.heights.size() != depth.pixel_count() || depth.foreground.size() != depth.pixel_count())
    throw InvalidInputError("the depth image's heights or mask do not match its size");
  if (std::find(depth.foreground.begin(), depth.foreground.end(), 1) == depth.foreground.end())
    throw InvalidInputError("the depth image has no foreground pixels");
  const std::size_t n = depth.pixel_count();
  const auto& z = depth.heights;
  const auto& fg = depth.foreground;

  // 1. Forward differences per pixel: gx to the right neighbour (x), gu to the one below (row
  // index u), each only between two object pixels (0 across the background).
  std::vector<float> gx(n, 0.0f), gu(n, 0.0f);
  std::vector<std::uint8_t> has_x(n, 0), has_u(n, 0);
#pragma omp parallel for schedule(static)
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const std::size_t i = depth.index(c, r);
      if (!fg[i]) continue;
      if (c + 1 < w && fg[i + 1]) {
        gx[i] = z[i + 1] - z[i];
        has_x[i] = 1;
      }
      if (r + 1 < h && fg[i + w]) {
        gu[i] = z[i + w] - z[i];
        has_u[i] = 1;
      }
    }

  // 2-3. Silhouettes, then attenuation of the magnitude (the direction is kept). A pixel whose
  // forward neighbour is missing along one axis (the last column or row, the object's edge)
  // takes its magnitude with that axis' backward difference, so that a plane's pixels are all
  // compressed alike.
  const double a = options.alpha;
  std::vector<double> magnitude_of(n, 0.0);
#pragma omp parallel for schedule(static)
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const std::size_t i = depth.index(c, r);
      const double x = has_x[i] ? gx[i] : (c > 0 && has_x[i - 1] ? gx[i - 1] : 0.0);
      const double u = has_u[i] ? gu[i] : (r > 0 && has_u[i - w] ? gu[i - w] : 0.0);
      magnitude_of[i] = std::hypot(x, u);
    }
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    const double g = magnitude_of[i];
    if (!(g > 0) || !(has_x[i] || has_u[i])) continue;
    double magnitude;
    if (g > options.tau) {
      magnitude = options.silhouette_step;
      // A removed silhouette is no data for the unsharp mask's blur.
      has_x[i] = has_u[i] = 0;
    } else {
      magnitude = std::log1p(a * g) / a;
    }
    gx[i] = static_cast<float>(gx[i] * magnitude / g);
    gu[i] = static_cast<float>(gu[i] * magnitude / g);
  }

  // 4. Unsharp masking, each component blurred over the differences that exist (our reading of
  // the paper: the digest's mask M = 1 - S - B, refined to the edges that have a difference).
  if (options.unsharp_gain > 0 && options.unsharp_sigma > 0) {
    const std::vector<float> bx = detail::masked_gaussian(gx, has_x, w, h, options.unsharp_sigma);
    const std::vector<float> bu = detail::masked_gaussian(gu, has_u, w, h, options.unsharp_sigma);
    const float k = static_cast<float>(options.unsharp_gain);
    for (std::size_t i = 0; i < n; ++i) {
      if (has_x[i]) gx[i] += k * (gx[i] - bx[i]);
      if (has_u[i]) gu[i] += k * (gu[i] - bu[i]);
    }
  }

  // 5. Integration: the blending solve on the plaque grid (rising diagonal) with beta = 0. Each
  // quad (c, r) has the triangles {a, d, b} (upper left: its top edge and left edge) and
  // {b, d, e} (lower right: bottom and right edges), in that order; the P1 gradient of a
  // triangle is exactly the differences along its two legs, so each triangle's target slope is
  // the processed differences of its legs (y up: the slope in y is minus the one along u).
  NormalImage grid_image;
  grid_image.width = w;
  grid_image.height = h;
  grid_image.foreground = fg;
  grid_image.normals.assign(n, Eigen::Vector3f::UnitZ());
  const PlanarMesh grid = full_grid_mesh(grid_image);
  Points2 slopes(grid.triangles.rows(), 2);
#pragma omp parallel for schedule(static)
  for (int r = 0; r < h - 1; ++r)
    for (int c = 0; c < w - 1; ++c) {
      const std::size_t i = depth.index(c, r);
      const Eigen::Index f = 2 * (static_cast<Eigen::Index>(r) * (w - 1) + c);
      slopes(f, 0) = gx[i];
      slopes(f, 1) = -gu[i];
      slopes(f + 1, 0) = gx[i + w];
      slopes(f + 1, 1) = -gu[i + 1];
    }
  ReliefParams params;
  params.beta = 0;
  params.energy = Energy::Gradient;
  params.solver = options.solver;
  params.tolerance = options.tolerance;
  params.max_iterations = options.max_iterations;
  BlendingSolver solver(grid, params);
  Eigen::VectorXd heights = solver.solve(slopes, 0.0);
  if (report) *report = solver.report();
  return heights;
}

}  // namespace basrelief
