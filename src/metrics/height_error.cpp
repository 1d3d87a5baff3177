#include <algorithm>
#include <cmath>

#include "basrelief/features.h"
#include "basrelief/geometry.h"
#include "basrelief/metrics.h"

namespace basrelief {

namespace {

// The outline band: 1 where an object pixel has a background pixel within 5 pixels, centre to
// centre. Exact, as the Euclidean distance transform it replaces (which measured to the nearest
// background pixel, so that 1 is next to it): per row, the horizontal distance to the row's
// nearest background pixel (capped past the radius), then for each pixel the rows within the
// radius. By hand because the one distance transform at hand is OpenCV's, whose libraries cost
// every error-mode run 8 M instructions of loading (core/opencv_module.h) for this one test.
std::vector<std::uint8_t> near_background(const std::vector<std::uint8_t>& foreground, int width,
                                          int height) {
  constexpr int kRadius = 5, kFar = kRadius + 1;
  const std::size_t w = static_cast<std::size_t>(width);
  std::vector<std::uint8_t> across(foreground.size());
  for (int r = 0; r < height; ++r) {
    const std::uint8_t* in = foreground.data() + r * w;
    std::uint8_t* out = across.data() + r * w;
    int since = kFar;
    for (int c = 0; c < width; ++c) {
      since = in[c] ? std::min(since + 1, kFar) : 0;
      out[c] = static_cast<std::uint8_t>(since);
    }
    since = kFar;
    for (int c = width - 1; c >= 0; --c) {
      since = in[c] ? std::min(since + 1, kFar) : 0;
      out[c] = static_cast<std::uint8_t>(std::min<int>(out[c], since));
    }
  }
  std::vector<std::uint8_t> near(foreground.size(), 0);
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c) {
      const std::size_t i = r * w + c;
      if (!foreground[i]) continue;
      for (int dy = -kRadius; dy <= kRadius && !near[i]; ++dy) {
        const int y = r + dy;
        if (y < 0 || y >= height) continue;
        const int dx = across[y * w + c];
        near[i] = dx * dx + dy * dy <= kRadius * kRadius;
      }
    }
  return near;
}

}  // namespace

HeightError height_error(const ReliefMesh& relief, const std::vector<double>& reference,
                         const std::vector<std::uint8_t>& foreground, int width, int height) {
  const std::size_t n = static_cast<std::size_t>(width) * height;
  if (reference.size() != n || foreground.size() != n)
    throw InvalidInputError("height_error: reference and mask must have width * height values");
  const std::vector<double> z = sample_heights_at_pixels(relief, width, height, std::nan(""));
  // The outline / interior split.
  const std::vector<std::uint8_t> outline = near_background(foreground, width, height);

  HeightError e;
  double lo = 1e300, hi = -1e300;
  for (std::size_t i = 0; i < n; ++i)
    if (foreground[i]) {
      lo = std::min(lo, reference[i]);
      hi = std::max(hi, reference[i]);
    }
  e.reference_range = hi > lo ? hi - lo : 0;
  const double scale = e.reference_range > 0 ? 1.0 / e.reference_range : 1.0;
  std::vector<double> errors;
  double sum = 0, sum_near = 0, sum_in = 0;
  std::size_t near = 0, in = 0;
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c) {
      const std::size_t i = static_cast<std::size_t>(r) * width + c;
      if (!foreground[i]) continue;
      // An uncovered object pixel counts as height 0 (a hole in the relief).
      const double value = std::isnan(z[i]) ? 0.0 : z[i];
      const double d = std::abs(value - reference[i]) * scale;
      errors.push_back(d);
      sum += d * d;
      if (outline[i]) {
        sum_near += d * d;
        ++near;
      } else {
        sum_in += d * d;
        ++in;
      }
    }
  e.pixels = errors.size();
  if (errors.empty()) return e;
  e.rms = std::sqrt(sum / static_cast<double>(errors.size()));
  e.rms_near_outline = near ? std::sqrt(sum_near / static_cast<double>(near)) : 0;
  e.rms_interior = in ? std::sqrt(sum_in / static_cast<double>(in)) : 0;
  e.max = *std::max_element(errors.begin(), errors.end());
  const std::size_t k = std::min(errors.size() - 1, static_cast<std::size_t>(0.99 * errors.size()));
  std::nth_element(errors.begin(), errors.begin() + static_cast<std::ptrdiff_t>(k), errors.end());
  e.p99 = errors[k];
  return e;
}

}  // namespace basrelief
