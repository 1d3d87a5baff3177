// What every depth-based method shares: the heightmap filters, the depth's normals, the names.

#include <algorithm>
#include <cmath>

#include "basrelief/methods.h"
#include "core/opencv_module.h"
#include "methods/masked_blur.h"

namespace basrelief {

namespace detail {

std::vector<float> masked_gaussian(const std::vector<float>& values,
                                   const std::vector<std::uint8_t>& mask, int width, int height,
                                   double sigma) {
  const std::size_t n = values.size();
  std::vector<float> out(n, 0.0f);
  if (!(sigma > 0)) {
    for (std::size_t i = 0; i < n; ++i) out[i] = mask[i] ? values[i] : 0.0f;
    return out;
  }
  std::vector<float> weighted(n), weight(n);
  for (std::size_t i = 0; i < n; ++i) {
    weight[i] = mask[i] ? 1.0f : 0.0f;
    weighted[i] = mask[i] ? values[i] : 0.0f;
  }
  const OpencvOps& cv = opencv_ops("blur the depth");
  std::vector<float> blurred_weighted(n), blurred_weight(n);
  cv.gaussian_blur(weighted.data(), height, width, sigma, blurred_weighted.data());
  cv.gaussian_blur(weight.data(), height, width, sigma, blurred_weight.data());
  for (std::size_t i = 0; i < n; ++i) {
    const float wsum = blurred_weight[i];
    // Far from every masked pixel the kernel's tail underflows: nothing to average.
    if (mask[i] && wsum > 1e-6f) out[i] = blurred_weighted[i] / wsum;
  }
  return out;
}

}  // namespace detail

namespace {

void require_sizes(const DepthImage& depth) {
  if (depth.width < 1 || depth.height < 1 || depth.heights.size() != depth.pixel_count() ||
      depth.foreground.size() != depth.pixel_count())
    throw InvalidInputError("the depth image's heights or mask do not match its size");
}

}  // namespace

const char* method_name(Method method) {
  switch (method) {
    case Method::Paper:
      return "paper";
    case Method::Direct:
      return "direct";
    case Method::Weyrich2007:
      return "weyrich2007";
    case Method::Sun2009:
      return "sun2009";
    case Method::Schuller2014:
      return "schuller2014";
    case Method::Ji2014:
      return "ji2014";
  }
  return "paper";
}

void validate(const DepthFilter& filter) {
  if (!(std::isfinite(filter.blur_sigma) && filter.blur_sigma >= 0 && filter.blur_sigma < 1e6))
    throw InvalidInputError("the blur's sigma must be a number >= 0 (pixels)",
                            "depth_filter.blur_sigma");
  if (!(std::isfinite(filter.gamma) && filter.gamma > 0 && filter.gamma < 1e3))
    throw InvalidInputError("gamma must be a number > 0 (and < 1000)", "depth_filter.gamma");
}

DepthImage filter_depth(const DepthImage& depth, const DepthFilter& filter) {
  require_sizes(depth);
  validate(filter);
  DepthImage out = depth;
  if (filter.blur_sigma > 0)
    out.heights = detail::masked_gaussian(depth.heights, depth.foreground, depth.width,
                                          depth.height, filter.blur_sigma);
  if (filter.gamma != 1) {
    float top = 0;
    for (std::size_t i = 0; i < out.heights.size(); ++i)
      if (out.foreground[i]) top = std::max(top, std::abs(out.heights[i]));
    if (top > 0)
      for (std::size_t i = 0; i < out.heights.size(); ++i) {
        const double h = out.heights[i];
        out.heights[i] =
            static_cast<float>(std::copysign(top * std::pow(std::abs(h) / top, filter.gamma), h));
      }
  }
  for (std::size_t i = 0; i < out.heights.size(); ++i)
    if (!out.foreground[i]) out.heights[i] = 0;
  return out;
}

namespace {

// The normal of object pixel (c, r) of a depth image whose arrays have been checked.
Eigen::Vector3f pixel_normal(const DepthImage& depth, int c, int r) {
  const int w = depth.width, h = depth.height;
  const auto& z = depth.heights;
  const auto& fg = depth.foreground;
  // The derivative along one axis from the object neighbours there are: central with both,
  // one-sided with one (a silhouette's slope is the object's, not the cliff's), else 0.
  auto derivative = [&](std::size_t i, bool has_minus, std::size_t minus, bool has_plus,
                        std::size_t plus) -> double {
    const bool m = has_minus && fg[minus], p = has_plus && fg[plus];
    if (m && p) return 0.5 * (static_cast<double>(z[plus]) - z[minus]);
    if (p) return static_cast<double>(z[plus]) - z[i];
    if (m) return static_cast<double>(z[i]) - z[minus];
    return 0.0;
  };
  const std::size_t i = depth.index(c, r);
  const double dx = derivative(i, c > 0, i - 1, c + 1 < w, i + 1);
  // y is up: the row above (r - 1) is the +y neighbour.
  const double dy = derivative(i, r + 1 < h, i + w, r > 0, i - w);
  return Eigen::Vector3d(-dx, -dy, 1.0).normalized().cast<float>();
}

}  // namespace

NormalImage normals_from_depth(const DepthImage& depth) {
  require_sizes(depth);
  const int w = depth.width, h = depth.height;
  NormalImage image;
  image.width = w;
  image.height = h;
  image.foreground = depth.foreground;
  image.normals.assign(depth.pixel_count(), Eigen::Vector3f::UnitZ());
#pragma omp parallel for schedule(static)
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      if (depth.foreground[depth.index(c, r)])
        image.normals[depth.index(c, r)] = pixel_normal(depth, c, r);
  return image;
}

Eigen::Vector3f depth_normal_at(const DepthImage& depth, int col, int row) {
  require_sizes(depth);
  if (col < 0 || row < 0 || col >= depth.width || row >= depth.height)
    throw InvalidInputError("depth_normal_at: pixel " + std::to_string(col) + ", " +
                            std::to_string(row) + " is outside the image");
  return depth.foreground[depth.index(col, row)] ? pixel_normal(depth, col, row)
                                                 : Eigen::Vector3f::UnitZ();
}

Eigen::VectorXd direct_heights(const DepthImage& depth) {
  require_sizes(depth);
  Eigen::VectorXd z(static_cast<Eigen::Index>(depth.pixel_count()));
  for (std::size_t i = 0; i < depth.pixel_count(); ++i)
    z[static_cast<Eigen::Index>(i)] = depth.foreground[i] ? depth.heights[i] : 0.0;
  return z;
}

}  // namespace basrelief
