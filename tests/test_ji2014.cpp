// ji2014 (methods.h), the Ji-style normal-image method, against the analytic cases of
// ../shared/paper/baselines.md sections 3 and 7.4, its style and layers, and through the CLI.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <functional>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "basrelief/io.h"
#include "basrelief/methods.h"
#include "basrelief/pipeline.h"
#include "basrelief/render.h"
#include "test_helpers.h"

namespace br = basrelief;
using br::testing::TempDir;

namespace {

// A normal image of the height field z(x, y) in METHOD.md coordinates (x = col + 0.5,
// y = h - row - 0.5), from its exact slopes, foreground where inside(x, y).
br::NormalImage normals_of(int w, int h,
                           const std::function<Eigen::Vector2d(double, double)>& slope,
                           const std::function<bool(double, double)>& inside = {}) {
  br::NormalImage image;
  image.width = w;
  image.height = h;
  image.normals.assign(image.pixel_count(), Eigen::Vector3f::UnitZ());
  image.foreground.assign(image.pixel_count(), 1);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const double x = c + 0.5, y = h - r - 0.5;
      const std::size_t i = image.index(c, r);
      image.foreground[i] = !inside || inside(x, y) ? 1 : 0;
      if (!image.foreground[i]) continue;
      const Eigen::Vector2d g = slope(x, y);
      image.normals[i] = Eigen::Vector3d(-g.x(), -g.y(), 1.0).normalized().cast<float>();
    }
  return image;
}

// Pure integration: no compression, no style, heights as integrated.
br::Ji2014Options plain(br::Ji2014Outline outline = br::Ji2014Outline::Free) {
  br::Ji2014Options o;
  o.alpha = 0;
  o.style = 0;
  o.target_height = 0;
  o.outline = outline;
  o.max_slope = 100;
  o.solver = br::SolverKind::Direct;
  return o;
}

// The hemisphere of digest section 7.4 scaled by s: radius 100 s px on the disk of radius 95 s px
// in a 256 s square.
struct Hemisphere {
  double scale;
  int size() const { return static_cast<int>(std::lround(256 * scale)); }
  double radius() const { return 100 * scale; }
  double centre() const { return size() / 2.0; }
  bool inside(double x, double y) const {
    return std::hypot(x - centre(), y - centre()) < 95 * scale;
  }
  double z(double x, double y) const {
    const double dx = x - centre(), dy = y - centre();
    return std::sqrt(radius() * radius() - dx * dx - dy * dy);
  }
  br::NormalImage image(bool bowl = false) const {
    const double sign = bowl ? -1 : 1;
    return normals_of(
        size(), size(),
        // An explicit return type: an Eigen expression returned by value would refer to a
        // temporary that is gone.
        [&](double x, double y) -> Eigen::Vector2d {
          return Eigen::Vector2d(-(x - centre()), -(y - centre())) * (sign / z(x, y));
        },
        [&](double x, double y) { return inside(x, y); });
  }
};

// RMS over the object of (heights - truth), after the best constant.
double rms_up_to_constant(const br::NormalImage& image, const Eigen::VectorXd& heights,
                          const std::function<double(double, double)>& truth) {
  double mean = 0;
  std::size_t n = 0;
  std::vector<double> d;
  for (int r = 0; r < image.height; ++r)
    for (int c = 0; c < image.width; ++c) {
      const std::size_t i = image.index(c, r);
      if (!image.foreground[i]) continue;
      d.push_back(heights[static_cast<Eigen::Index>(i)] - truth(c + 0.5, image.height - r - 0.5));
      mean += d.back();
      ++n;
    }
  mean /= static_cast<double>(n);
  double sum = 0;
  for (double v : d) sum += (v - mean) * (v - mean);
  return std::sqrt(sum / static_cast<double>(n));
}

// Mean height over the object divided by the highest: 2/3 for a hemisphere, 1 for a plate.
double flatness(const br::NormalImage& image, const Eigen::VectorXd& heights) {
  double sum = 0, top = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < image.pixel_count(); ++i)
    if (image.foreground[i]) {
      const double z = heights[static_cast<Eigen::Index>(i)];
      sum += z;
      top = std::max(top, z);
      ++n;
    }
  return sum / static_cast<double>(n) / top;
}

}  // namespace

// A constant normal gives a plane of its slope, whatever the direction, with and without an
// outline; compression turns slope s into C(s) = ln(1 + alpha s) / alpha and keeps a plane.
TEST(Ji2014, AConstantNormalGivesAPlane) {
  const int w = 40, h = 30;
  const std::vector<Eigen::Vector2d> slopes = {{0.7, 0}, {0, -1.3}, {0.4, 0.9}, {-2, -0.5}};
  for (const Eigen::Vector2d& g : slopes) {
    for (const double alpha : {0.0, 1.0}) {
      for (const bool disk : {false, true}) {
        const br::NormalImage image =
            disk ? normals_of(
                       w, h, [&](double, double) { return g; },
                       [](double x, double y) { return std::hypot(x - 20, y - 15) < 12; })
                 : normals_of(w, h, [&](double, double) { return g; });
        br::Ji2014Options o = plain();
        o.alpha = alpha;
        const Eigen::VectorXd z = br::ji2014(image, o);
        const double magnitude = alpha > 0 ? std::log1p(alpha * g.norm()) / alpha : g.norm();
        const Eigen::Vector2d expected = g * (magnitude / g.norm());
        const double error = rms_up_to_constant(
            image, z, [&](double x, double y) { return expected.x() * x + expected.y() * y; });
        EXPECT_LT(error, 1e-6) << g.transpose() << " alpha " << alpha << " disk " << disk;
        // The lowest object pixel stands on the ground.
        double lowest = 1e9;
        for (std::size_t i = 0; i < image.pixel_count(); ++i)
          if (image.foreground[i]) lowest = std::min(lowest, z[static_cast<Eigen::Index>(i)]);
        EXPECT_NEAR(lowest, 0.0, 1e-6);
      }
    }
  }
}

// Digest sections 3 and 7.4: the hemisphere, R = 100 px on the disk of radius 95 px in 256^2,
// without compression or constraints, integrates to the sphere up to a constant: RMSE 0.0043 px
// (the digest's section 0 solver: 0.0044 px). Each facet's slope is its legs' trapezoid mean of
// the pixels' slopes, so the error is second order: the same sphere at half and double the
// resolution lands 0.0082 and 0.0022 px off, the error relative to the radius falling 4 times
// per halving of the pixel. Flipping the normals' slopes gives the inverted bowl.
TEST(Ji2014, HemisphereIntegratesToTheSphere) {
  std::vector<double> errors;
  for (const double scale : {0.5, 1.0, 2.0}) {
    const Hemisphere sphere{scale};
    const br::NormalImage image = sphere.image();
    br::Ji2014Options o = plain();
    o.solver = br::SolverKind::Auto;
    o.tolerance = 1e-10;
    o.max_iterations = 5000;
    const Eigen::VectorXd z = br::ji2014(image, o);
    errors.push_back(
        rms_up_to_constant(image, z, [&](double x, double y) { return sphere.z(x, y); }));
    if (scale == 1.0) {
      EXPECT_LT(errors.back(), 0.005);
      const Eigen::VectorXd bowl = br::ji2014(sphere.image(true), o);
      EXPECT_LT(
          rms_up_to_constant(image, bowl, [&](double x, double y) { return -sphere.z(x, y); }),
          0.005);
    }
  }
  // Relative to the radius (50, 100, 200 px).
  EXPECT_LT(errors[1] / 100, errors[0] / 50 / 3) << errors[0] << " " << errors[1];
  EXPECT_LT(errors[2] / 200, errors[1] / 100 / 3) << errors[1] << " " << errors[2];
}

// The style moves the relief from round to flat: the flatness (mean height over the highest)
// rises with the style at every step, from the dome's at 0 to a plate's near 1.
TEST(Ji2014, StyleMovesTheReliefFromRoundToFlat) {
  const Hemisphere sphere{0.5};
  const br::NormalImage image = sphere.image();
  br::Ji2014Options o;  // defaults: compression, outline at 0, target height
  o.solver = br::SolverKind::Direct;
  double previous = 0;
  std::vector<double> measured;
  for (const double style : {0.0, 0.2, 0.4, 0.6, 0.8, 1.0}) {
    o.style = style;
    const Eigen::VectorXd z = br::ji2014(image, o);
    const double f = flatness(image, z);
    measured.push_back(f);
    EXPECT_GT(f, previous + 0.01) << "style " << style;
    previous = f;
    // The target height holds at every style.
    EXPECT_NEAR(z.maxCoeff(), 0.04 * image.width, 1e-9);
  }
  EXPECT_LT(measured.front(), 0.75);  // a dome: about 2/3
  EXPECT_GT(measured.back(), 0.9);    // a plate
}

// Layers: two halves, a ramp of slope 1 ending in a steep band (the rim of the front layer) and
// a flat part. In the round style the layer boundary's slopes are set to 0: the halves meet
// without a step, where without layers the steep band makes a cliff. In the flat style each
// layer goes to its own plate, the mean of its round heights, with the step between the plates
// at the boundary. A label image of one value is no layers at all.
TEST(Ji2014, LayersMeetWithoutAStepWhenRoundAndStandOnTheirPlatesWhenFlat) {
  const int w = 96, h = 24;
  const br::NormalImage image = normals_of(w, h, [](double x, double) {
    const int c = static_cast<int>(x);
    return Eigen::Vector2d(c < 47 ? 1.0 : c == 47 ? 8.0 : 0.0, 0);
  });
  std::vector<std::uint32_t> halves(image.pixel_count()), one(image.pixel_count(), 7);
  for (std::size_t i = 0; i < halves.size(); ++i) halves[i] = (i % w) < 48 ? 3 : 5;
  auto at = [&](const Eigen::VectorXd& z, int c, int r) { return z[r * w + c]; };
  auto jump = [&](const Eigen::VectorXd& z) { return at(z, 48, h / 2) - at(z, 47, h / 2); };

  br::Ji2014Options o = plain();
  const Eigen::VectorXd no_layers = br::ji2014(image, o);
  EXPECT_GT(jump(no_layers), 2.0);
  o.layers = halves;
  const Eigen::VectorXd round = br::ji2014(image, o);
  EXPECT_NEAR(jump(round), 0.0, 1e-6);
  o.layers = one;
  EXPECT_LT((br::ji2014(image, o) - no_layers).cwiseAbs().maxCoeff(), 1e-9);

  // The plates: the means of the round relief over each layer.
  double left = 0, right = 0;
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) (c < 48 ? left : right) += at(round, c, r) / (48.0 * h);
  o.layers = halves;
  o.style = 1;
  const Eigen::VectorXd flat = br::ji2014(image, o);
  // Within each layer the flat relief stays level (the round ramp spans 47 px), the plates stand
  // apart by the difference of their means (the whole relief is lifted to stand on 0), and the
  // step between them lies within a few pixels of the boundary.
  const int r = h / 2;
  for (int c = 4; c < 44; ++c) EXPECT_NEAR(at(flat, c, r), at(flat, 24, r), 1.0) << c;
  for (int c = 52; c < 92; ++c) EXPECT_NEAR(at(flat, c, r), at(flat, 72, r), 1.0) << c;
  EXPECT_NEAR(at(flat, 72, r) - at(flat, 24, r), right - left, 0.1 * (right - left));
  EXPECT_GT(at(flat, 52, r) - at(flat, 43, r), 0.9 * (right - left));
}

// The outline held at 0: the background stays 0 and the relief meets it there, its highest point
// at the target height.
TEST(Ji2014, TheOutlineMeetsTheGroundAndTheTargetHeightHolds) {
  const Hemisphere sphere{0.5};
  const br::NormalImage image = sphere.image();
  br::Ji2014Options o;
  o.solver = br::SolverKind::Direct;
  o.style = 0;
  const Eigen::VectorXd z = br::ji2014(image, o);
  double rim = 0;
  for (int r = 1; r + 1 < image.height; ++r)
    for (int c = 1; c + 1 < image.width; ++c) {
      const std::size_t i = image.index(c, r);
      if (!image.foreground[i]) {
        EXPECT_EQ(z[static_cast<Eigen::Index>(i)], 0.0);
        continue;
      }
      const bool on_outline = !image.foreground[i - 1] || !image.foreground[i + 1] ||
                              !image.foreground[i - image.width] ||
                              !image.foreground[i + image.width];
      if (on_outline) rim = std::max(rim, z[static_cast<Eigen::Index>(i)]);
    }
  EXPECT_NEAR(z.maxCoeff(), 0.04 * image.width, 1e-9);
  EXPECT_LT(rim, 0.1 * z.maxCoeff());
}

TEST(Ji2014, OptionsThatCannotWorkNameTheirParameter) {
  const br::NormalImage image = Hemisphere{0.25}.image();
  auto parameter_of = [&](const std::function<void(br::Ji2014Options&)>& change) {
    br::Ji2014Options o;
    change(o);
    try {
      br::ji2014(image, o);
    } catch (const br::InvalidInputError& e) {
      return e.parameter();
    }
    return std::string("none");
  };
  EXPECT_EQ(parameter_of([](auto& o) { o.style = 1.5; }), "ji.style");
  EXPECT_EQ(parameter_of([](auto& o) { o.style = NAN; }), "ji.style");
  EXPECT_EQ(parameter_of([](auto& o) { o.alpha = -1; }), "ji.alpha");
  EXPECT_EQ(parameter_of([](auto& o) { o.max_slope = 0; }), "ji.max_slope");
  EXPECT_EQ(parameter_of([](auto& o) { o.target_height = INFINITY; }), "ji.target_height");
  EXPECT_EQ(parameter_of([](auto& o) { o.layer_step = -1; }), "ji.layer_step");
  EXPECT_EQ(parameter_of([](auto& o) { o.layers = {1, 2, 3}; }), "ji.layers");
  // Adaptive meshing is the paper's method's only.
  br::ReliefOptions relief;
  relief.method = br::Method::Ji2014;
  relief.mesh = br::MeshMode::Adaptive;
  try {
    br::make_relief(image, relief);
    ADD_FAILURE() << "adaptive ji2014 accepted";
  } catch (const br::InvalidInputError& e) {
    EXPECT_EQ(e.parameter(), "mesh");
  }
}

// Through make_relief: full and error meshes carry the method's grid heights; the error mesh
// stays within its bound of them.
TEST(Ji2014, MakeReliefMeshesItsHeightsInFullAndErrorModes) {
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 64, 64);
  br::ReliefOptions o;
  o.method = br::Method::Ji2014;
  o.mesh = br::MeshMode::Full;
  const br::ReliefResult full = br::make_relief(image, o);
  const Eigen::VectorXd grid = br::ji2014(image, o.ji);
  ASSERT_EQ(full.levels.size(), 1u);
  EXPECT_EQ(full.method, br::Method::Ji2014);
  EXPECT_LT((full.levels[0].heights - grid).cwiseAbs().maxCoeff(), 1e-9);
  o.mesh = br::MeshMode::Error;
  o.max_error_fraction = 0.01;
  o.measure_appearance = true;
  const br::ReliefResult error = br::make_relief(image, o);
  const br::ReliefLevel& level = error.levels[0];
  EXPECT_LT(level.stats.facets, full.levels[0].stats.facets);
  ASSERT_TRUE(level.error_vs_full.has_value());
  EXPECT_LE(level.error_vs_full->max, 0.01 + 1e-9);
  ASSERT_TRUE(level.appearance.has_value());
  EXPECT_GT(level.appearance->pixels, 0u);
}

// A depth image given ji2014 runs it on the depth's normals, as the paper's method does, and says
// so.
TEST(Ji2014, OnADepthImageItRunsOnTheDepthsNormals) {
  br::DepthImage depth;
  depth.width = depth.height = 48;
  depth.heights.assign(depth.pixel_count(), 0.0f);
  depth.foreground.assign(depth.pixel_count(), 0);
  for (int r = 0; r < 48; ++r)
    for (int c = 0; c < 48; ++c) {
      const double d2 = (c - 23.5) * (c - 23.5) + (r - 23.5) * (r - 23.5);
      if (d2 >= 18 * 18) continue;
      depth.foreground[depth.index(c, r)] = 1;
      depth.heights[depth.index(c, r)] = static_cast<float>(std::sqrt(30.0 * 30.0 - d2));
    }
  br::ReliefOptions o;
  o.method = br::Method::Ji2014;
  o.mesh = br::MeshMode::Full;
  const br::ReliefResult from_depth = br::make_relief(depth, o);
  const br::ReliefResult from_normals = br::make_relief(br::normals_from_depth(depth), o);
  ASSERT_EQ(from_depth.levels.size(), 1u);
  EXPECT_LT((from_depth.levels[0].heights - from_normals.levels[0].heights).cwiseAbs().maxCoeff(),
            1e-12);
  ASSERT_FALSE(from_depth.levels[0].warnings.empty());
  EXPECT_NE(from_depth.levels[0].warnings.back().find("ji2014"), std::string::npos);
}

// A session keeps the paper's factorised system: asked for another method, it refuses instead of
// silently making the paper's relief.
TEST(Ji2014, ASessionRefusesAnotherMethod) {
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 32, 32);
  br::ReliefOptions o;
  o.mesh = br::MeshMode::Full;
  o.method = br::Method::Ji2014;
  try {
    br::ReliefSession session(image, o);
    ADD_FAILURE() << "a ji2014 session was made";
  } catch (const br::InvalidInputError& e) {
    EXPECT_EQ(e.parameter(), "method");
  }
  o.method = br::Method::Paper;
  br::ReliefSession session(image, o);
  o.method = br::Method::Ji2014;
  EXPECT_THROW(session.set_options(o), br::InvalidInputError);
}

// A label image: each distinct colour one label, numbered in order of appearance; the wrong size
// and an unreadable file are refused.
TEST(Ji2014, LabelImagesReadEachDistinctValueAsALayer) {
  TempDir dir;
  cv::Mat colours(4, 6, CV_8UC3, cv::Scalar(10, 20, 30));
  colours(cv::Rect(3, 0, 3, 4)).setTo(cv::Scalar(10, 20, 31));
  colours.at<cv::Vec3b>(3, 0) = cv::Vec3b(200, 0, 0);
  cv::imwrite(dir.file("l.png"), colours);
  const std::vector<std::uint32_t> labels = br::load_label_image(dir.file("l.png"), 6, 4);
  ASSERT_EQ(labels.size(), 24u);
  EXPECT_EQ(labels[0], 0u);
  EXPECT_EQ(labels[3], 1u);
  EXPECT_EQ(labels[5], 1u);
  EXPECT_EQ(labels[18], 2u);  // row 3, column 0
  EXPECT_EQ(labels[19], 0u);
  cv::imwrite(dir.file("grey.png"), cv::Mat(4, 6, CV_16UC1, cv::Scalar(500)));
  for (std::uint32_t l : br::load_label_image(dir.file("grey.png"), 6, 4)) EXPECT_EQ(l, 0u);
  try {
    br::load_label_image(dir.file("l.png"), 7, 4);
    ADD_FAILURE() << "a label image of the wrong size was accepted";
  } catch (const br::InvalidInputError& e) {
    EXPECT_EQ(e.parameter(), "ji.layers");
  }
  EXPECT_THROW(br::load_label_image(dir.file("missing.png"), 6, 4), br::IOError);
}
