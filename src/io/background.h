#pragma once
// The background decision of the image readers (normal images and depth images): a mask, alpha,
// NaN, the border's uniform colour, a colour given by the caller, or none; what was decided, how
// many pixels it covers, and a warning when a border looks like a background but is not uniform.
// One implementation for both readers: pixels are N channel values compared exactly.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "basrelief/io.h"
#include "io/image_input.h"

namespace basrelief::detail {

template <std::size_t N>
using Pixel = std::array<float, N>;

/// The border's pixel indices, each once, in order around the image (top row left to right, right
/// column down, bottom row right to left, left column up): neighbours in the list are neighbours
/// in the image.
std::vector<std::size_t> border_ring(int width, int height);

/// The most frequent value on the border and how many of the border's pixels hold it.
template <std::size_t N>
struct BorderValue {
  Pixel<N> value{};
  std::size_t count = 0, border = 0;
  /// The rule's threshold: at least a quarter of the border.
  [[nodiscard]] bool holds_border() const { return 4 * count >= border; }
};

template <std::size_t N, class Allocator>
BorderValue<N> most_frequent_border_value(const std::vector<Pixel<N>, Allocator>& px, int w,
                                          int h) {
  std::vector<Pixel<N>> border;
  for (std::size_t i : border_ring(w, h)) border.push_back(px[i]);
  std::sort(border.begin(), border.end());
  BorderValue<N> out;
  out.border = border.size();
  std::size_t run = 0;
  for (std::size_t k = 0; k < border.size(); ++k) {
    run = (k > 0 && border[k] == border[k - 1]) ? run + 1 : 1;
    if (run > out.count) {
      out.count = run;
      out.value = border[k];
    }
  }
  return out;
}

/// Clears fg at every pixel equal to `value` that is connected to the border (4-neighbours)
/// through such pixels. Returns how many it cleared.
///
/// A span fill: each run of such pixels along a row is cleared at once, and the rows above and
/// below it are searched for runs to go on from. The set is the connected region whatever the
/// order; a stack of single pixels, each split into row and column by a division, took 4.7 ms of
/// a 1024 px depth image's 24 ms load.
template <std::size_t N, class Allocator>
std::size_t clear_border_region(const std::vector<Pixel<N>, Allocator>& px, int w, int h,
                                const Pixel<N>& value, std::vector<std::uint8_t>& fg) {
  const auto wide = static_cast<std::size_t>(w);
  const auto clearable = [&](std::size_t i) { return fg[i] && px[i] == value; };
  std::vector<std::array<int, 2>> seeds;  // (row, column)
  for (std::size_t i : border_ring(w, h))
    if (clearable(i)) seeds.push_back({static_cast<int>(i / wide), static_cast<int>(i % wide)});
  std::size_t cleared = 0;
  while (!seeds.empty()) {
    const auto [r, c] = seeds.back();
    seeds.pop_back();
    const std::size_t row = static_cast<std::size_t>(r) * wide;
    if (!clearable(row + static_cast<std::size_t>(c))) continue;
    int lo = c, hi = c;
    while (lo > 0 && clearable(row + static_cast<std::size_t>(lo - 1))) --lo;
    while (hi + 1 < w && clearable(row + static_cast<std::size_t>(hi + 1))) ++hi;
    std::fill(fg.begin() + static_cast<std::ptrdiff_t>(row + static_cast<std::size_t>(lo)),
              fg.begin() + static_cast<std::ptrdiff_t>(row + static_cast<std::size_t>(hi) + 1),
              std::uint8_t{0});
    cleared += static_cast<std::size_t>(hi - lo + 1);
    for (const int next : {r - 1, r + 1}) {
      if (next < 0 || next >= h) continue;
      const std::size_t other = static_cast<std::size_t>(next) * wide;
      bool in_run = false;
      for (int x = lo; x <= hi; ++x) {
        const bool clear = clearable(other + static_cast<std::size_t>(x));
        if (clear && !in_run) seeds.push_back({next, x});
        in_run = clear;
      }
    }
  }
  return cleared;
}

/// When most of the border (3/4) lies within `tolerance` (in channel units) of one colour, the
/// border's median, yet the colour is not uniform and varies from pixel to pixel rather than
/// smoothly (noise, a lossy save, dithering, not a gently sloping relief): a line saying so.
/// Otherwise empty. `shown` scales values for the message (255 for [0, 1] channels).
std::string near_uniform_border_warning(const std::vector<std::vector<float>>& border_channels,
                                        float tolerance, double shown);

/// What the rule decided: flags 1 = object, and the words for the user.
struct BackgroundDecision {
  std::vector<std::uint8_t> foreground;
  std::string from;      ///< "mask", "alpha", "nan", "rule", "colour" or "none".
  std::string decision;  ///< What and why, with the pixels it covers.
  std::size_t background_pixels = 0;
  std::vector<double> colour;  ///< "rule" and "colour": the background's channel values.
  std::vector<std::string> warnings;
};

/// The inputs of the decision besides the pixels.
struct BackgroundInputs {
  const Background& background;
  MaskSource mask;
  std::span<const float> alpha;  ///< Empty without alpha; else in [0, 1].
  bool has_nan = false;          ///< Depth: some values are NaN.
  /// Channel values times `unit` are in [0, 1] (for matching a given colour).
  double unit = 1;
  /// Channel values times `shown` are what messages show (255 for [0, 1] channels).
  double shown = 255;
  const char* image = "the image";  ///< How the mask's size message names the image.
  /// Whether to look for a border that is nearly, but not exactly, uniform.
  bool check_near_uniform = true;
};

std::string describe_pixels(std::size_t count);
std::string describe_value(const float* values, std::size_t n, double shown);
/// \throw InvalidInputError for a mode that contradicts the mask (given or missing).
void check_background_mode(const BackgroundInputs& in);

template <std::size_t N, class Allocator>
BackgroundDecision decide_background(const std::vector<Pixel<N>, Allocator>& px, int w, int h,
                                     const BackgroundInputs& in) {
  check_background_mode(in);
  const std::size_t n = px.size();
  BackgroundDecision out;
  out.foreground.assign(n, 1);
  const BackgroundMode mode = in.background.mode;
  const std::string asked = mode == BackgroundMode::Auto ? "auto: " : "as given: ";
  auto count_background = [&] {
    out.background_pixels = static_cast<std::size_t>(
        std::count(out.foreground.begin(), out.foreground.end(), std::uint8_t{0}));
    return describe_pixels(out.background_pixels);
  };
  if (mode == BackgroundMode::None) {
    out.from = "none";
    out.decision = "as given: none, every pixel is object";
    return out;
  }
  if (mode == BackgroundMode::Mask || (mode == BackgroundMode::Auto && in.mask.given())) {
    out.foreground = mask_from_source(in.mask, w, h, in.image);
    out.from = "mask";
    out.decision = asked + "the mask, " + count_background();
    return out;
  }
  if (mode == BackgroundMode::Colour) {
    Pixel<N> colour{};
    for (std::size_t k = 0; k < N; ++k) colour[k] = static_cast<float>(in.background.colour[k]);
    const double tolerance = 0.5 / 255.0;
    for (std::size_t i = 0; i < n; ++i) {
      bool match = true;
      for (std::size_t k = 0; k < N && match; ++k)
        match = std::abs(px[i][k] * in.unit - colour[k]) < tolerance;
      if (match) out.foreground[i] = 0;
    }
    out.from = "colour";
    out.colour.assign(in.background.colour.begin(), in.background.colour.begin() + N);
    out.decision = "as given: " + background_name(in.background) + ", " + count_background();
    return out;
  }
  if (!in.alpha.empty() && *std::min_element(in.alpha.begin(), in.alpha.end()) < 0.5f) {
    for (std::size_t i = 0; i < n; ++i) out.foreground[i] = in.alpha[i] >= 0.5f ? 1 : 0;
    out.from = "alpha";
    out.decision = "auto: alpha < 0.5, " + count_background();
    return out;
  }
  if (in.has_nan) {
    for (std::size_t i = 0; i < n; ++i)
      if (std::isnan(px[i][0])) out.foreground[i] = 0;
    out.from = "nan";
    out.decision = "auto: the NaN values, " + count_background();
    return out;
  }
  const BorderValue<N> border = most_frequent_border_value(px, w, h);
  const std::string what = describe_value(border.value.data(), N, in.shown);
  if (border.holds_border()) {
    clear_border_region(px, w, h, border.value, out.foreground);
    out.from = "rule";
    for (std::size_t k = 0; k < N; ++k) out.colour.push_back(border.value[k] * in.unit);
    out.decision =
        "auto: the border's uniform " + what + ", connected to the border, " + count_background();
    return out;
  }
  out.from = "none";
  out.decision = "auto: none (no value holds a quarter of the border; the most frequent, " + what +
                 ", holds " + std::to_string(100 * border.count / border.border) + "%)";
  if (in.check_near_uniform) {
    const std::vector<std::size_t> ring = border_ring(w, h);
    std::vector<std::vector<float>> channels(N, std::vector<float>(ring.size()));
    for (std::size_t j = 0; j < ring.size(); ++j)
      for (std::size_t k = 0; k < N; ++k)
        channels[k][j] = static_cast<float>(px[ring[j]][k] * in.unit);
    const std::string warning =
        near_uniform_border_warning(channels, 4.0f / 255.0f, in.shown / in.unit);
    if (!warning.empty()) out.warnings.push_back(warning);
  }
  return out;
}

}  // namespace basrelief::detail
