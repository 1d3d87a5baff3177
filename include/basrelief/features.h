#pragma once
/// \file features.h
/// Feature lines on the normal image and the sampling density they induce (paper Sec. 3, Eq. 1;
/// METHOD.md stages 1-2).

#include <vector>

#include "basrelief/types.h"

namespace basrelief {

struct FeatureOptions {
  /// Canny hysteresis thresholds on the gradient magnitude of the normal image (units: change of
  /// a unit normal's component per pixel, Sobel-scaled). Negative = automatic: the given
  /// percentiles of the magnitude over the object's pixels.
  double canny_low = -1;
  double canny_high = -1;
  double auto_low_percentile = 90;
  double auto_high_percentile = 98;
  /// The object's outline (object pixels next to background) is a feature too.
  bool include_mask_boundary = true;
};

/// Feature pixels of an image.
struct FeatureMap {
  int width = 0, height = 0;
  std::vector<std::uint8_t> feature;     ///< width * height, 1 = feature pixel.
  double canny_low = 0, canny_high = 0;  ///< The thresholds used.
  std::size_t count = 0;                 ///< Feature pixels.
};

/// Canny on the 3-channel normal image (per pixel, the channel with the largest Sobel gradient)
/// plus the mask boundary.
FeatureMap detect_features(const NormalImage& image, const FeatureOptions& options = {});

/// Euclidean distance in pixels from each pixel centre to the nearest pixel where `targets` is
/// set (exact distance transform); width * height values, 0 on targets; width + height
/// everywhere when there is no target.
std::vector<float> distance_to(const std::vector<std::uint8_t>& targets, int width, int height);

/// Distance in pixels from each pixel centre to the nearest feature pixel (exact Euclidean
/// distance transform); width * height values, 0 on features.
std::vector<float> feature_distance(const FeatureMap& features);

/// The unit of d in Eq. 1, in pixels, calibrated (with the Canny percentiles above and
/// AdaptiveMeshOptions::density_scale) on the shared models rendered at 1024 px so that the
/// facet count depends on k about as in the paper's Fig. 6; see README "Calibration".
constexpr double kDensityDistanceUnit = 0.2;

/// rho = 1 / max(d / unit, 1)^k for distances d in pixels (Eq. 1 with d measured in `unit` pixels).
std::vector<float> density_from_distance(const std::vector<float>& distance, double k,
                                         double unit = kDensityDistanceUnit);

/// Parses "5/9", "0.5" or "1" into a number. \throw InvalidInputError if it is not one.
double parse_fraction(const std::string& text);

}  // namespace basrelief
