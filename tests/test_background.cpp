// The background decision of the image readers (issue 13): alpha, the border's uniform colour, a
// given colour, none, a mask; what it says, and the reliefs it leads to. Inputs are analytic.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <vector>

#include "basrelief/io.h"
#include "basrelief/pipeline.h"
#include "basrelief/render.h"

namespace br = basrelief;

namespace {

// The [0,1] channel encoding of a unit normal, quantised to `levels` (255 or 65535).
template <class T>
void encode(const Eigen::Vector3f& n, double levels, T* out) {
  for (int k = 0; k < 3; ++k)
    out[k] = static_cast<T>(std::lrint(std::clamp((n[k] + 1.0) * 0.5, 0.0, 1.0) * levels));
}

// The image's samples: RGBA with alpha = foreground, or RGB with `background` (0-255 each, or
// per pixel through `noise`) on the background pixels.
template <class T>
std::vector<T> samples_of(const br::NormalImage& image, int channels,
                          const std::array<int, 3>& background = {0, 0, 0}, int noise = 0) {
  const double levels = sizeof(T) == 1 ? 255.0 : 65535.0;
  std::vector<T> out(image.pixel_count() * static_cast<std::size_t>(channels));
  std::uint32_t state = 12345;  // a fixed LCG: the same noise every run
  for (std::size_t i = 0; i < image.pixel_count(); ++i) {
    T* p = &out[i * channels];
    if (image.foreground[i]) {
      encode(image.normals[i], levels, p);
    } else {
      for (int k = 0; k < 3; ++k) {
        int v = background[k];
        if (noise > 0) {
          state = state * 1664525u + 1013904223u;
          v += static_cast<int>((state >> 16) % static_cast<std::uint32_t>(2 * noise + 1)) - noise;
        }
        p[k] = static_cast<T>(std::lrint(std::clamp(v, 0, 255) * (levels / 255.0)));
      }
    }
    if (channels == 4) p[3] = image.foreground[i] ? static_cast<T>(levels) : T{0};
  }
  return out;
}

template <class T>
br::NormalImage load(const std::vector<T>& data, const br::NormalImage& like, int channels,
                     br::LoadOptions options, br::LoadReport* report) {
  br::PixelSamples s;
  s.data = data.data();
  s.size_bytes = data.size() * sizeof(T);
  s.width = like.width;
  s.height = like.height;
  s.channels = channels;
  s.type = sizeof(T) == 1 ? br::SampleType::UInt8 : br::SampleType::UInt16;
  options.normal_y = br::NormalY::Up;
  return br::normal_image_from_samples(s, options, report);
}

std::size_t count_foreground(const std::vector<std::uint8_t>& fg) {
  return static_cast<std::size_t>(std::count(fg.begin(), fg.end(), std::uint8_t{1}));
}

}  // namespace

// White, black, grey, flat-blue and an arbitrary colour: the same object mask as the alpha
// version, in 8 and 16 bits, found by auto and by the colour given. The cap's apex is flat, so on
// the flat-blue ground it is exactly the background's colour: auto keeps it (not connected to the
// border).
TEST(Background, UniformColoursGiveTheSameMaskAsAlpha) {
  const br::NormalImage cap = br::render_analytic_normals(br::spherical_cap(), 96, 80);
  for (const bool sixteen : {false, true}) {
    br::LoadReport alpha_report;
    const br::NormalImage with_alpha =
        sixteen ? load(samples_of<std::uint16_t>(cap, 4), cap, 4, {}, &alpha_report)
                : load(samples_of<std::uint8_t>(cap, 4), cap, 4, {}, &alpha_report);
    ASSERT_EQ(alpha_report.background_from, "alpha");
    ASSERT_EQ(with_alpha.foreground, cap.foreground);
    const std::size_t background = cap.pixel_count() - count_foreground(cap.foreground);
    EXPECT_EQ(alpha_report.background_pixels, background);
    for (const auto& [name, colour] :
         {std::pair{"white", std::array{255, 255, 255}}, std::pair{"black", std::array{0, 0, 0}},
          std::pair{"grey", std::array{128, 128, 128}},
          std::pair{"128,128,255", std::array{128, 128, 255}},
          std::pair{"#3a7bd5", std::array{0x3a, 0x7b, 0xd5}}}) {
      const std::string what = std::string(name) + (sixteen ? " 16-bit" : " 8-bit");
      br::LoadReport report;
      const br::NormalImage found =
          sixteen ? load(samples_of<std::uint16_t>(cap, 3, colour), cap, 3, {}, &report)
                  : load(samples_of<std::uint8_t>(cap, 3, colour), cap, 3, {}, &report);
      EXPECT_EQ(report.background_from, "rule") << what;
      EXPECT_TRUE(found.foreground == with_alpha.foreground) << what;
      EXPECT_EQ(report.background_pixels, background) << what;
      ASSERT_EQ(report.background_colour.size(), 3u) << what;
      for (int k = 0; k < 3; ++k)
        EXPECT_NEAR(report.background_colour[k] * 255.0, colour[k], 1e-3) << what;
      EXPECT_NE(report.background_decision.find("uniform colour"), std::string::npos)
          << report.background_decision;
      EXPECT_NE(report.background_decision.find(std::to_string(background) + " pixels"),
                std::string::npos)
          << report.background_decision;
      EXPECT_TRUE(report.warnings.empty()) << what;
      if (colour == std::array{128, 128, 255}) continue;  // the apex has this colour too
      br::LoadOptions given;
      given.background = br::parse_background(name);
      const br::NormalImage by_colour =
          sixteen ? load(samples_of<std::uint16_t>(cap, 3, colour), cap, 3, given, &report)
                  : load(samples_of<std::uint8_t>(cap, 3, colour), cap, 3, given, &report);
      EXPECT_EQ(report.background_from, "colour") << what;
      EXPECT_TRUE(by_colour.foreground == with_alpha.foreground) << what;
    }
  }
}

// The flat-border rule of old took every near-flat border-connected pixel: a smooth relief that
// fills the frame lost its margins. The uniform-colour rule finds no background there, and the
// relief is the one of an explicit full mask.
TEST(Background, FrameFillingSmoothReliefKeepsItsMargins) {
  const int size = 128;
  const br::NormalImage bump =
      br::render_analytic_normals(br::gaussian_bump(0.15, 0.2), size, size);
  ASSERT_EQ(count_foreground(bump.foreground), bump.pixel_count());
  for (const bool sixteen : {false, true}) {
    br::LoadReport report;
    const br::NormalImage found =
        sixteen ? load(samples_of<std::uint16_t>(bump, 3), bump, 3, {}, &report)
                : load(samples_of<std::uint8_t>(bump, 3), bump, 3, {}, &report);
    EXPECT_EQ(report.background_from, "none") << report.background_decision;
    EXPECT_EQ(report.foreground_pixels, bump.pixel_count());
    EXPECT_TRUE(report.warnings.empty()) << report.warnings.front();
    br::LoadOptions masked;
    masked.mask_pixels.assign(bump.pixel_count(), 1);
    br::LoadReport mask_report;
    const br::NormalImage full =
        sixteen ? load(samples_of<std::uint16_t>(bump, 3), bump, 3, masked, &mask_report)
                : load(samples_of<std::uint8_t>(bump, 3), bump, 3, masked, &mask_report);
    EXPECT_EQ(mask_report.background_from, "mask");
    br::ReliefOptions options;
    options.mesh = br::MeshMode::Full;
    const br::ReliefResult a = br::make_relief(found, options), b = br::make_relief(full, options);
    const Eigen::VectorXd& ha = a.levels[0].heights;
    const Eigen::VectorXd& hb = b.levels[0].heights;
    const double range = hb.maxCoeff() - hb.minCoeff();
    ASSERT_GT(range, 1.0);
    EXPECT_LE((ha - hb).cwiseAbs().maxCoeff(), 1e-3 * range);
  }
}

// A border that is almost one colour (a lossy save, noise) is not taken, and the user hears why.
TEST(Background, NoisyUniformBorderIsNotTakenButWarns) {
  const br::NormalImage cap = br::render_analytic_normals(br::spherical_cap(), 80, 80);
  br::LoadReport report;
  const br::NormalImage noisy =
      load(samples_of<std::uint8_t>(cap, 3, {128, 128, 128}, 2), cap, 3, {}, &report);
  EXPECT_EQ(report.background_from, "none") << report.background_decision;
  EXPECT_EQ(count_foreground(noisy.foreground), cap.pixel_count());
  ASSERT_EQ(report.warnings.size(), 1u);
  EXPECT_NE(report.warnings[0].find("looks like a background"), std::string::npos)
      << report.warnings[0];
  // The smooth frame-filling relief above does not warn (asserted there); nor does a clean one.
  load(samples_of<std::uint8_t>(cap, 3, {128, 128, 128}), cap, 3, {}, &report);
  EXPECT_TRUE(report.warnings.empty());
}

TEST(Background, NoneKeepsEveryPixelAndModesThatContradictAreRefused) {
  const br::NormalImage cap = br::render_analytic_normals(br::spherical_cap(), 40, 40);
  const std::vector<std::uint8_t> rgba = samples_of<std::uint8_t>(cap, 4);
  br::LoadOptions none;
  none.background.mode = br::BackgroundMode::None;
  br::LoadReport report;
  const br::NormalImage all = load(rgba, cap, 4, none, &report);
  EXPECT_EQ(report.background_from, "none");
  EXPECT_EQ(report.background_pixels, 0u);
  EXPECT_EQ(count_foreground(all.foreground), cap.pixel_count());
  // Background pixels were (0,0,0): invalid normals, repaired and counted.
  EXPECT_EQ(report.repaired_pixels, cap.pixel_count() - count_foreground(cap.foreground));

  auto parameter_of = [&](const br::LoadOptions& options) -> std::string {
    try {
      load(rgba, cap, 4, options, nullptr);
    } catch (const br::InvalidInputError& e) {
      return e.parameter();
    }
    return "(no error)";
  };
  br::LoadOptions mask_without_mask;
  mask_without_mask.background.mode = br::BackgroundMode::Mask;
  EXPECT_EQ(parameter_of(mask_without_mask), "background");
  br::LoadOptions none_with_mask = none;
  none_with_mask.mask_pixels.assign(cap.pixel_count(), 1);
  EXPECT_EQ(parameter_of(none_with_mask), "background");
  br::LoadOptions mask = mask_without_mask;
  mask.mask_pixels.assign(cap.pixel_count(), 1);
  EXPECT_EQ(parameter_of(mask), "(no error)");
  // A colour no pixel has: nothing is background.
  br::LoadOptions red;
  red.background = br::parse_background("255,0,0");
  load(rgba, cap, 4, red, &report);
  EXPECT_EQ(report.background_pixels, 0u);
}

TEST(Background, ParsesNamesHexAndTriplesAndRefusesTheRest) {
  EXPECT_EQ(br::parse_background("auto").mode, br::BackgroundMode::Auto);
  EXPECT_EQ(br::parse_background("None").mode, br::BackgroundMode::None);
  EXPECT_EQ(br::parse_background("mask").mode, br::BackgroundMode::Mask);
  for (const auto& [text, r, g, b] :
       {std::tuple{"white", 255, 255, 255}, std::tuple{"BLACK", 0, 0, 0},
        std::tuple{"gray", 128, 128, 128}, std::tuple{"#FF8000", 255, 128, 0},
        std::tuple{"12,34,56", 12, 34, 56}}) {
    const br::Background bg = br::parse_background(text);
    EXPECT_EQ(bg.mode, br::BackgroundMode::Colour) << text;
    EXPECT_DOUBLE_EQ(bg.colour[0] * 255, r) << text;
    EXPECT_DOUBLE_EQ(bg.colour[1] * 255, g) << text;
    EXPECT_DOUBLE_EQ(bg.colour[2] * 255, b) << text;
  }
  EXPECT_EQ(br::background_name(br::parse_background("#ff8000")), "colour #ff8000");
  for (const char* bad : {"", "purple", "#12345", "#1234567", "#gg0000", "256,0,0", "1,2",
                          "1,2,3,4", "-1,0,0", "1.5,2,3", "auto2"}) {
    try {
      br::parse_background(bad);
      ADD_FAILURE() << "'" << bad << "' was accepted";
    } catch (const br::InvalidInputError& e) {
      EXPECT_EQ(e.parameter(), "background") << bad;
    }
  }
}

// Depth images take the same modes: none keeps every value (the ground is then the lowest), a
// grey colour is the background and the ground, a coloured one is refused.
TEST(Background, DepthImagesTakeTheModesToo) {
  const int w = 24, h = 20;
  std::vector<std::uint8_t> grey(static_cast<std::size_t>(w) * h, 10);
  for (int r = 6; r < 14; ++r)
    for (int c = 8; c < 16; ++c) grey[static_cast<std::size_t>(r) * w + c] = 60;
  br::PixelSamples s;
  s.data = grey.data();
  s.size_bytes = grey.size();
  s.width = w;
  s.height = h;
  s.channels = 1;
  br::DepthLoadReport report;
  br::depth_image_from_samples(s, {}, &report);
  EXPECT_EQ(report.background_from, "rule");
  EXPECT_EQ(report.background_pixels, grey.size() - 64);
  EXPECT_DOUBLE_EQ(report.ground, 10);
  br::DepthLoadOptions options;
  options.background.mode = br::BackgroundMode::None;
  br::depth_image_from_samples(s, options, &report);
  EXPECT_EQ(report.background_from, "none");
  EXPECT_EQ(report.foreground_pixels, grey.size());
  options.background = br::parse_background("10,10,10");
  const br::DepthImage by_colour = br::depth_image_from_samples(s, options, &report);
  EXPECT_EQ(report.background_from, "colour");
  EXPECT_EQ(report.foreground_pixels, 64u);
  EXPECT_DOUBLE_EQ(report.ground, 10);
  EXPECT_GT(by_colour.heights[static_cast<std::size_t>(10) * w + 10], 0.0f);
  options.background = br::parse_background("10,10,11");
  EXPECT_THROW(br::depth_image_from_samples(s, options), br::InvalidInputError);
}

// The border rule's fill (a span fill since session 6) clears exactly the pixels of the value
// connected to the border through such pixels: held against a plain search of 4-neighbours, on
// random mazes of two values, with pixels already cleared (fg 0) acting as walls.
#include <queue>
#include <random>

#include "io/background.h"

TEST(Background, TheBorderFillClearsExactlyTheConnectedRegion) {
  std::mt19937 random(3);
  for (int trial = 0; trial < 60; ++trial) {
    const int w = 1 + static_cast<int>(random() % 40), h = 1 + static_cast<int>(random() % 30);
    const std::size_t n = static_cast<std::size_t>(w) * h;
    const unsigned density = 30 + random() % 50;  // % of pixels holding the value
    std::vector<br::detail::Pixel<1>> px(n);
    std::vector<std::uint8_t> fg(n, 1);
    for (std::size_t i = 0; i < n; ++i) {
      px[i] = {random() % 100 < density ? 7.0f : 2.0f};
      if (random() % 20 == 0) fg[i] = 0;
    }
    const br::detail::Pixel<1> value = {7.0f};
    std::vector<std::uint8_t> expected = fg;
    std::size_t expected_count = 0;
    std::queue<std::pair<int, int>> queue;
    auto visit = [&](int r, int c) {
      const std::size_t i = static_cast<std::size_t>(r) * w + c;
      if (expected[i] && px[i] == value) {
        expected[i] = 0;
        ++expected_count;
        queue.push({r, c});
      }
    };
    for (int c = 0; c < w; ++c) visit(0, c), visit(h - 1, c);
    for (int r = 0; r < h; ++r) visit(r, 0), visit(r, w - 1);
    while (!queue.empty()) {
      const auto [r, c] = queue.front();
      queue.pop();
      if (r > 0) visit(r - 1, c);
      if (r + 1 < h) visit(r + 1, c);
      if (c > 0) visit(r, c - 1);
      if (c + 1 < w) visit(r, c + 1);
    }
    const std::size_t count = br::detail::clear_border_region(px, w, h, value, fg);
    EXPECT_EQ(fg, expected) << w << " x " << h;
    EXPECT_EQ(count, expected_count) << w << " x " << h;
  }
}
