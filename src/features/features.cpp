#include "basrelief/features.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <stdexcept>

#include "core/opencv_module.h"

namespace basrelief {

namespace {

// Sobel derivatives of the normal image are at most 8 in magnitude (unit normals); scaled by
// this they fit the 16-bit integers cv::Canny takes for precomputed gradients.
constexpr float kGradientScale = 1000.0f;

// OpenCV's saturate_cast<short>(float): rounded to nearest, ties to even, then clamped. (For the
// values here, |v| <= 8000 sqrt 2; OpenCV differs only beyond the range of int.)
std::int16_t to_int16(float v) {
  return static_cast<std::int16_t>(std::clamp<long>(std::lrint(v), -32768, 32767));
}

double percentile(std::vector<float> values, double p) {
  if (values.empty()) return 0;
  const std::size_t i =
      std::min(values.size() - 1, static_cast<std::size_t>(p / 100.0 * values.size()));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(i), values.end());
  return values[i];
}

}  // namespace

FeatureMap detect_features(const NormalImage& image, const FeatureOptions& options) {
  const int w = image.width, h = image.height;
  // Sobel derivatives a band of rows at a time, each band with a row of the image above and below
  // (the replicated edge row at the image's top and bottom, as BORDER_REPLICATE gives): the same
  // values as over the whole image, without nine float planes of it (36 bytes a pixel); a band of a
  // million pixels keeps the number of calls (and of OpenCV thread-pool wake-ups) small.
  const detail::OpencvOps& cv = detail::opencv_ops("find the feature lines");
  const std::size_t plane = static_cast<std::size_t>(w);
  std::vector<std::int16_t> gx(image.pixel_count()), gy(image.pixel_count());
  std::vector<float> magnitudes;
  magnitudes.reserve(static_cast<std::size_t>(
      std::count(image.foreground.begin(), image.foreground.end(), std::uint8_t{1})));
  const int band = std::max(1, std::min(h, (1 << 20) / std::max(1, w)));
  const std::size_t band_values = static_cast<std::size_t>(band + 2) * plane;
  std::vector<float> channels[3], dx[3], dy[3], best_m(static_cast<std::size_t>(band) * plane);
  for (int k = 0; k < 3; ++k) {
    channels[k].resize(band_values);
    dx[k].resize(band_values);
    dy[k].resize(band_values);
  }
  for (int r0 = 0; r0 < h; r0 += band) {
    const int rows = std::min(band, h - r0);
#pragma omp parallel for schedule(dynamic, 16)
    for (int k = 0; k < rows + 2; ++k) {
      const int r = std::clamp(r0 - 1 + k, 0, h - 1);
      for (int c = 0; c < w; ++c) {
        const Eigen::Vector3f& n = image.normals[image.index(c, r)];
        for (int ch = 0; ch < 3; ++ch)
          channels[ch][static_cast<std::size_t>(k) * plane + c] = n[ch];
      }
    }
    for (int k = 0; k < 3; ++k)
      cv.sobel(channels[k].data(), rows + 2, w, dx[k].data(), dy[k].data());
      // Per pixel, the channel with the strongest gradient (METHOD.md stage 1).
#pragma omp parallel for schedule(dynamic, 16)
    for (int k = 0; k < rows; ++k) {
      const int r = r0 + k;
      for (int c = 0; c < w; ++c) {
        const std::size_t at = static_cast<std::size_t>(k + 1) * plane + c;
        int best = 0;
        float m_best = -1;
        for (int ch = 0; ch < 3; ++ch) {
          const float m = dx[ch][at] * dx[ch][at] + dy[ch][at] * dy[ch][at];
          if (m > m_best) {
            m_best = m;
            best = ch;
          }
        }
        const float sx = dx[best][at] * kGradientScale, sy = dy[best][at] * kGradientScale;
        gx[image.index(c, r)] = to_int16(sx);
        gy[image.index(c, r)] = to_int16(sy);
        best_m[static_cast<std::size_t>(k) * plane + c] = m_best;
      }
    }
    for (int k = 0; k < rows; ++k)
      for (int c = 0; c < w; ++c)
        if (image.foreground[image.index(c, r0 + k)])
          magnitudes.push_back(std::sqrt(best_m[static_cast<std::size_t>(k) * plane + c]));
  }
  for (int k = 0; k < 3; ++k) {
    std::vector<float>().swap(channels[k]);
    std::vector<float>().swap(dx[k]);
    std::vector<float>().swap(dy[k]);
  }
  std::vector<float>().swap(best_m);
  FeatureMap out;
  out.width = w;
  out.height = h;
  out.canny_high = options.canny_high >= 0 ? options.canny_high
                                           : percentile(magnitudes, options.auto_high_percentile);
  out.canny_low = options.canny_low >= 0 ? options.canny_low
                                         : percentile(magnitudes, options.auto_low_percentile);
  if (out.canny_low > out.canny_high) std::swap(out.canny_low, out.canny_high);
  std::vector<std::uint8_t> edges(image.pixel_count(), 0);
  if (out.canny_high > 0)
    cv.canny(gx.data(), gy.data(), h, w, out.canny_low * kGradientScale,
             out.canny_high * kGradientScale, edges.data());
  out.feature.assign(image.pixel_count(), 0);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const std::size_t i = image.index(c, r);
      bool f = edges[i] != 0 && image.foreground[i];
      if (options.include_mask_boundary && image.foreground[i]) {
        const bool edge_of_mask =
            (c > 0 && !image.foreground[i - 1]) || (c + 1 < w && !image.foreground[i + 1]) ||
            (r > 0 && !image.foreground[i - w]) || (r + 1 < h && !image.foreground[i + w]);
        f = f || edge_of_mask;
      }
      out.feature[i] = f ? 1 : 0;
      out.count += f ? 1 : 0;
    }
  return out;
}

std::vector<float> distance_to(const std::vector<std::uint8_t>& targets, int width, int height) {
  std::vector<float> out(targets.size());
  if (std::none_of(targets.begin(), targets.end(), [](std::uint8_t t) { return t != 0; })) {
    std::fill(out.begin(), out.end(), static_cast<float>(width + height));
    return out;
  }
  std::vector<std::uint8_t> not_target(targets.size());
  for (std::size_t i = 0; i < targets.size(); ++i) not_target[i] = targets[i] ? 0 : 255;
  detail::opencv_ops("measure the distance to the feature lines")
      .distance(not_target.data(), height, width, out.data());
  return out;
}

std::vector<float> feature_distance(const FeatureMap& features) {
  return distance_to(features.feature, features.width, features.height);
}

std::vector<float> density_from_distance(const std::vector<float>& distance, double k,
                                         double unit) {
  if (!(k >= 0) || !std::isfinite(k)) throw InvalidInputError("k must be a number >= 0");
  if (!(unit > 0)) throw InvalidInputError("the distance unit must be > 0");
  std::vector<float> rho(distance.size());
  const float inv_unit = static_cast<float>(1.0 / unit), kf = static_cast<float>(k);
  for (std::size_t i = 0; i < distance.size(); ++i)
    rho[i] = std::pow(std::max(distance[i] * inv_unit, 1.0f), -kf);
  return rho;
}

double parse_fraction(const std::string& text) {
  auto parse = [&](const std::string& s) {
    double v = 0;
    const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || ptr != s.data() + s.size() || s.empty())
      throw InvalidInputError("'" + text + "' is not a number or a fraction such as 5/9");
    return v;
  };
  const auto slash = text.find('/');
  if (slash == std::string::npos) return parse(text);
  const double den = parse(text.substr(slash + 1));
  if (den == 0) throw InvalidInputError("'" + text + "' divides by zero");
  return parse(text.substr(0, slash)) / den;
}

}  // namespace basrelief
