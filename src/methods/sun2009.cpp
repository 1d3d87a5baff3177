// Sun, Rosin, Martin, Langbein 2009, "Bas-Relief Generation Using Adaptive Histogram
// Equalization", as ../shared/paper/baselines.md section 2 reads it: gradient-weighted, clipped
// histogram equalisation over windows of several sizes, averaged. The windows are tiles whose
// mappings are interpolated between tile centres (Zuiderveld's CLAHE), so the cost per window
// size is one pass over the pixels plus one clipped histogram per tile.

#include <algorithm>
#include <cmath>
#include <numeric>

#include "basrelief/methods.h"

namespace basrelief {

namespace {

void require(bool ok, const char* message, const char* parameter) {
  if (!ok) throw InvalidInputError(message, parameter);
}

// Holds each bin to `limit` and spreads the excess evenly over all bins until none exceeds it:
// the result is min(H, L) + e with e = (total - sum min(H, L)) / K and L + e = limit, L found by
// bisection (the left side grows with L). Needs limit >= total / K.
void clip_histogram(std::vector<double>& hist, double limit) {
  const double total = std::accumulate(hist.begin(), hist.end(), 0.0);
  const double k = static_cast<double>(hist.size());
  const double top = *std::max_element(hist.begin(), hist.end());
  if (top <= limit || total <= 0) return;
  auto excess_at = [&](double level) {
    double kept = 0;
    for (double v : hist) kept += std::min(v, level);
    return (total - kept) / k;
  };
  double lo = 0, hi = top;
  for (int it = 0; it < 60 && hi - lo > 1e-12 * top; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (mid + excess_at(mid) < limit)
      lo = mid;
    else
      hi = mid;
  }
  const double level = 0.5 * (lo + hi), even = excess_at(level);
  for (double& v : hist) v = std::min(v, level) + even;
}

// The equalisation of one window size: per pixel, the mappings of the (up to) four tiles whose
// centres surround it, weighted bilinearly over the tiles that hold object pixels.
void equalise(const std::vector<double>& t, const std::vector<double>& weight,
              const std::vector<std::uint8_t>& fg, int w, int h, double fraction,
              const Sun2009Options& o, std::vector<double>& sum) {
  const int bins = o.bins;
  const int longer = std::max(w, h);
  // Tiles of at least 8 pixels, and few enough that their mappings take at most 2^25 values
  // (128 MB): smaller windows hold too few pixels for a histogram of `bins` bins anyway.
  const double most_tiles = std::max(1.0, std::ldexp(1.0, 25) / (bins + 1.0));
  const int fit = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(w) * h / most_tiles)));
  const int size =
      fraction >= 1
          ? longer
          : std::min(longer, std::max({8, fit, static_cast<int>(std::lround(fraction * longer))}));
  const int tx = std::max(1, (w + size - 1) / size), ty = std::max(1, (h + size - 1) / size);
  auto bin_of = [&](double v, double& frac) {
    const double x = std::clamp(v, 0.0, 1.0) * bins;
    const int b = std::min(bins - 1, static_cast<int>(x));
    frac = std::clamp(x - b, 0.0, 1.0);
    return b;
  };
  // Cumulative mapping per tile: cdf[k] = share of the weight in bins below k (bins + 1 values).
  std::vector<std::vector<float>> cdf(static_cast<std::size_t>(tx) * ty);
  std::vector<std::uint8_t> has_data(cdf.size(), 0);
#pragma omp parallel for schedule(dynamic)
  for (int tile = 0; tile < tx * ty; ++tile) {
    const int i = tile % tx, j = tile / tx;
    std::vector<double> hist(static_cast<std::size_t>(bins), 0.0);
    double total = 0;
    for (int r = j * size; r < std::min(h, (j + 1) * size); ++r)
      for (int c = i * size; c < std::min(w, (i + 1) * size); ++c) {
        const std::size_t p = static_cast<std::size_t>(r) * w + c;
        if (!fg[p]) continue;
        double frac;
        hist[static_cast<std::size_t>(bin_of(t[p], frac))] += weight[p];
        total += weight[p];
      }
    if (!(total > 0)) continue;
    if (o.clip > 0) clip_histogram(hist, o.clip * total / bins);
    std::vector<float>& m = cdf[static_cast<std::size_t>(tile)];
    m.resize(static_cast<std::size_t>(bins) + 1);
    double run = 0;
    for (double v : hist) run += v;
    double below = 0;
    m[0] = 0;
    for (int k = 0; k < bins; ++k) {
      below += hist[static_cast<std::size_t>(k)];
      m[static_cast<std::size_t>(k) + 1] = static_cast<float>(below / run);
    }
    has_data[static_cast<std::size_t>(tile)] = 1;
  }
  // Tile centres along one axis and the pair (and weight of the second) around a pixel centre.
  struct Between {
    int first = 0;
    double second_weight = 0;
  };
  auto locate_all = [&](int tiles, int extent) {
    auto centre = [&](int k) { return 0.5 * (k * size + std::min(extent, (k + 1) * size)); };
    std::vector<Between> out(static_cast<std::size_t>(extent));
    int first = 0;
    for (int q = 0; q < extent; ++q) {
      const double p = q + 0.5;
      while (first + 1 < tiles && centre(first + 1) <= p) ++first;
      Between& b = out[static_cast<std::size_t>(q)];
      b.first = first;
      if (first + 1 < tiles && p > centre(first))
        b.second_weight = (p - centre(first)) / (centre(first + 1) - centre(first));
    }
    return out;
  };
  const std::vector<Between> columns = locate_all(tx, w), rows = locate_all(ty, h);
#pragma omp parallel for schedule(static)
  for (int r = 0; r < h; ++r) {
    const int j0 = rows[static_cast<std::size_t>(r)].first;
    const double wy = rows[static_cast<std::size_t>(r)].second_weight;
    for (int c = 0; c < w; ++c) {
      const std::size_t p = static_cast<std::size_t>(r) * w + c;
      if (!fg[p]) continue;
      const int i0 = columns[static_cast<std::size_t>(c)].first;
      const double wx = columns[static_cast<std::size_t>(c)].second_weight;
      double frac;
      const int b = bin_of(t[p], frac);
      double value = 0, weights = 0;
      for (int dj = 0; dj < 2; ++dj)
        for (int di = 0; di < 2; ++di) {
          const double wt = (di ? wx : 1 - wx) * (dj ? wy : 1 - wy);
          const int i = std::min(i0 + di, tx - 1), j = std::min(j0 + dj, ty - 1);
          const std::size_t tile = static_cast<std::size_t>(j) * tx + i;
          if (!(wt > 0) || !has_data[tile]) continue;
          const std::vector<float>& m = cdf[tile];
          value +=
              wt * (m[static_cast<std::size_t>(b)] +
                    frac * (m[static_cast<std::size_t>(b) + 1] - m[static_cast<std::size_t>(b)]));
          weights += wt;
        }
      // The pixel's own tile holds object pixels (this one), so some weight is always there
      // unless the pixel sits exactly between tiles of which only empty ones have weight.
      sum[p] += weights > 0 ? value / weights : t[p];
    }
  }
}

}  // namespace

void validate(const Sun2009Options& o) {
  for (double f : o.windows)
    require(std::isfinite(f) && f > 0, "window sizes must be fractions > 0 of the longer side",
            "sun.windows");
  require(std::isfinite(o.clip) && (o.clip == 0 || (o.clip >= 1 && o.clip < 1e12)),
          "the clip factor must be 0 (none) or a number >= 1", "sun.clip");
  require(o.bins >= 2 && o.bins <= (1 << 20), "the number of bins must be in [2, 1048576]",
          "sun.bins");
  require(std::isfinite(o.weight_power) && o.weight_power >= 0 && o.weight_power <= 16,
          "the weight power must be in [0, 16]", "sun.weight_power");
  require(std::isfinite(o.weight_floor) && o.weight_floor >= 0 && o.weight_floor < 1e12,
          "the weight floor must be a number >= 0", "sun.weight_floor");
  require(std::isfinite(o.slope_cap) && o.slope_cap > 0 && o.slope_cap < 1e12,
          "the slope cap must be a number > 0", "sun.slope_cap");
  require(std::isfinite(o.height) && o.height >= 0 && o.height < 1e12,
          "the output height must be a number >= 0", "sun.height");
}

Eigen::VectorXd sun2009(const DepthImage& depth, const Sun2009Options& options) {
  validate(options);
  const int w = depth.width, h = depth.height;
  if (w < 1 || h < 1 || depth.heights.size() != depth.pixel_count() ||
      depth.foreground.size() != depth.pixel_count())
    throw InvalidInputError("the depth image's heights or mask do not match its size");
  const auto& fg = depth.foreground;
  const auto& z = depth.heights;
  const std::size_t n = depth.pixel_count();
  double lo = INFINITY, hi = -INFINITY;
  for (std::size_t i = 0; i < n; ++i)
    if (fg[i]) {
      lo = std::min(lo, static_cast<double>(z[i]));
      hi = std::max(hi, static_cast<double>(z[i]));
    }
  if (!(hi >= lo)) throw InvalidInputError("the depth image has no foreground pixels");
  const double height = options.height > 0 ? options.height : 0.04 * std::max(w, h);

  // 1. Heights normalised to [0, 1] over the object (a flat object maps to 0).
  std::vector<double> t(n, 0.0);
  const double range = hi - lo;
  for (std::size_t i = 0; i < n; ++i)
    if (fg[i] && range > 0) t[i] = (z[i] - lo) / range;

  // 2. Gradient weights (our reading of the paper): slopes in pixels, central differences,
  // one-sided at the background, capped.
  std::vector<double> weight(n, 1.0);
  if (options.weight_power != 0) {
    auto diff = [&](std::size_t i, bool has_m, std::size_t m, bool has_p, std::size_t p) {
      const bool a = has_m && fg[m], b = has_p && fg[p];
      if (a && b) return 0.5 * (static_cast<double>(z[p]) - z[m]);
      if (b) return static_cast<double>(z[p]) - z[i];
      if (a) return static_cast<double>(z[i]) - z[m];
      return 0.0;
    };
#pragma omp parallel for schedule(static)
    for (int r = 0; r < h; ++r)
      for (int c = 0; c < w; ++c) {
        const std::size_t i = depth.index(c, r);
        if (!fg[i]) continue;
        const double gx = diff(i, c > 0, i - 1, c + 1 < w, i + 1);
        const double gy = diff(i, r > 0, i - w, r + 1 < h, i + w);
        const double s = std::min(std::hypot(gx, gy), options.slope_cap);
        weight[i] = std::pow(s + options.weight_floor, options.weight_power);
      }
  }
  for (std::size_t i = 0; i < n; ++i)
    if (fg[i] && !(weight[i] > 0)) weight[i] = 0;

  // 3-4. One equalisation per window size, averaged.
  std::vector<double> sum(n, 0.0);
  const std::vector<double> windows =
      options.windows.empty() ? std::vector<double>{0.125, 0.25, 0.5} : options.windows;
  for (double fraction : windows) equalise(t, weight, fg, w, h, fraction, options, sum);
  Eigen::VectorXd out = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(n));
  const double scale = height / static_cast<double>(windows.size());
  for (std::size_t i = 0; i < n; ++i)
    if (fg[i]) out[static_cast<Eigen::Index>(i)] = scale * sum[i];
  return out;
}

}  // namespace basrelief
