#pragma once
// A Gaussian blur normalised over a mask: (G * (M v)) / (G * M), so that values outside the mask
// (the background, removed silhouettes) neither bleed into the result nor pull it toward 0.

#include <cstdint>
#include <vector>

namespace basrelief::detail {

/// Blurs `values` (width * height, row-major) with a Gaussian of `sigma` pixels, normalised over
/// the pixels where `mask` is nonzero; pixels outside the mask get 0, and so do pixels with no
/// masked pixel within reach. sigma <= 0 returns the values masked.
std::vector<float> masked_gaussian(const std::vector<float>& values,
                                   const std::vector<std::uint8_t>& mask, int width, int height,
                                   double sigma);

}  // namespace basrelief::detail
