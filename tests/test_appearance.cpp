// The appearance error: the angle between a relief's surface normals and the normals it was made
// from, in the relief's own pixel frame (also after the output scale and a solid's base).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>

#include "basrelief/export.h"
#include "basrelief/io.h"
#include "basrelief/metrics.h"
#include "basrelief/pipeline.h"
#include "basrelief/reconstruct.h"
#include "basrelief/render.h"
#include "basrelief/report.h"
#include "basrelief/sampling.h"
#include "test_helpers.h"

namespace br = basrelief;

namespace {

// A plane z = a x + b y over the square [0, n]^2: two triangles covering every pixel.
br::ReliefMesh plane(int n, double a, double b) {
  br::ReliefMesh m;
  m.vertices.resize(4, 3);
  const double s = n;
  m.vertices << 0, 0, 0, s, 0, a * s, s, s, a * s + b * s, 0, s, b * s;
  m.triangles.resize(2, 3);
  m.triangles << 0, 1, 2, 0, 2, 3;
  return m;
}

br::NormalImage flat_image(int n, Eigen::Vector3f normal) {
  br::NormalImage image;
  image.width = image.height = n;
  image.normals.assign(static_cast<std::size_t>(n) * n, normal.normalized());
  image.foreground.assign(static_cast<std::size_t>(n) * n, 1);
  return image;
}

br::ReliefOptions full_options(double beta) {
  br::ReliefOptions o;
  o.mesh = br::MeshMode::Full;
  o.params.beta = beta;
  return o;
}

// The appearance error of make_relief's relief (pixel units, no scale) of an analytic scene.
br::AppearanceError analytic_error(const br::AnalyticSurface& surface, int size, double beta) {
  const br::NormalImage image = br::render_analytic_normals(surface, size, size);
  const br::ReliefResult result = br::make_relief(image, full_options(beta));
  return br::appearance_error(result.levels[0].relief, image);
}

}  // namespace

TEST(Appearance, ATiltedPlaneAgainstUpwardNormalsIsItsTilt) {
  // z = 0.5 x: normal (-0.5, 0, 1) / |.|, at atan(0.5) from (0, 0, 1) at every pixel.
  const br::AppearanceError e =
      br::appearance_error(plane(8, 0.5, 0), flat_image(8, Eigen::Vector3f(0, 0, 1)));
  EXPECT_EQ(e.pixels, 64u);
  EXPECT_EQ(e.uncovered, 0u);
  const double expected = std::atan(0.5) * 180 / M_PI;
  EXPECT_NEAR(e.mean, expected, 1e-9);
  EXPECT_NEAR(e.max, expected, 1e-9);
  EXPECT_NEAR(e.median, expected, 1e-9);
  EXPECT_NEAR(e.degrees[9], expected, 1e-6);
  // And the plane against its own normal: 0.
  const br::AppearanceError same = br::appearance_error(
      plane(8, 0.5, -0.25), flat_image(8, Eigen::Vector3f(-0.5f, 0.25f, 1.0f)));
  EXPECT_LT(same.max, 1e-4);  // float normals
}

TEST(Appearance, TheExactHeightsOnThePixelGridConvergeAtSecondOrder) {
  // The metric itself: the pixel grid lifted to the exact heights of a smooth scene. Its vertices
  // sit on the pixel centres; the area-weighted normal over each pixel is second-order accurate
  // (a one-sided facet normal would be first order: halving, not quartering, per doubling).
  double previous = 0;
  for (int size : {64, 128, 256}) {
    const br::NormalImage image = br::render_analytic_normals(br::sine_patch(), size, size);
    const std::vector<double> z = br::analytic_heights(br::sine_patch(), size, size);
    const br::PlanarMesh grid = br::full_grid_mesh(image);
    Eigen::VectorXd h(grid.vertices.rows());
    for (Eigen::Index v = 0; v < h.size(); ++v) {
      const int c = static_cast<int>(grid.vertices(v, 0));
      const int r = static_cast<int>(size - grid.vertices(v, 1));
      h[v] = z[static_cast<std::size_t>(r) * size + c];
    }
    const br::AppearanceError e = br::appearance_error(br::lift(grid, h), image);
    std::cout << "exact sine heights at " << size << " px: median " << e.median << " deg\n";
    if (previous > 0) {
      EXPECT_GT(previous / e.median, 3.5) << size;
    }
    previous = e.median;
  }
}

TEST(Appearance, AnIntegrableFieldAtBetaZeroShrinksWithResolutionAndFlatteningGrowsIt) {
  for (const auto& [name, surface] : {std::pair{"sine patch", br::sine_patch()},
                                      std::pair{"spherical cap", br::spherical_cap()}}) {
    double previous = 0;
    for (int size : {64, 128, 256}) {
      const br::AppearanceError e = analytic_error(surface, size, 0.0);
      const br::AppearanceError flat = analytic_error(surface, size, 1.0);
      std::cout << name << " at " << size << " px, beta 0: mean " << e.mean << " median "
                << e.median << " p95 " << e.p95 << " max " << e.max << " deg; beta 1: mean "
                << flat.mean << " median " << flat.median << " deg\n";
      EXPECT_EQ(e.uncovered, 0u);
      const std::vector<std::uint8_t> object =
          br::render_analytic_normals(surface, size, size).foreground;
      EXPECT_EQ(e.pixels, static_cast<std::size_t>(std::count(object.begin(), object.end(), 1)));
      // The outline's band of pixels (where the background's z = 0 meets the slope) thins as
      // 1 / size; inside, the solve matches the field.
      if (previous > 0) {
        EXPECT_LT(e.mean, previous / 1.4) << name << " " << size;
      }
      previous = e.mean;
      EXPECT_LT(e.median, 0.5) << name << " " << size;
      EXPECT_GT(flat.mean, 10 * e.mean) << name << " " << size;
      EXPECT_GT(flat.median, 10.0) << name << " " << size;
    }
    EXPECT_LT(previous, 0.5) << name;
  }
}

TEST(Appearance, TheSameReliefScaledAndSolidHasTheSameError) {
  const br::NormalImage image = br::render_analytic_normals(br::spherical_cap(), 96, 80);
  br::ReliefOptions o;  // adaptive, the default
  o.params.beta = 0.05;
  const br::ReliefResult pixels = br::make_relief(image, o);
  const br::AppearanceError reference = br::appearance_error(pixels.levels[0].relief, image);
  o.scale.width_mm = 100;
  o.scale.height = 5;
  o.solid = true;
  const br::ReliefResult printed = br::make_relief(image, o);
  const br::ReliefLevel& level = printed.levels[0];
  ASSERT_GT(level.relief.triangles.rows(), pixels.levels[0].relief.triangles.rows());  // a solid
  const br::ReliefMesh top =
      br::relief_top_surface(level.relief, br::ReliefFrame{level.xy_scale, level.z_scale});
  EXPECT_EQ(top.triangles.rows(), pixels.levels[0].relief.triangles.rows());
  const br::AppearanceError e = br::appearance_error(top, image);
  EXPECT_EQ(e.pixels, reference.pixels);
  EXPECT_NEAR(e.mean, reference.mean, 1e-9);
  EXPECT_NEAR(e.max, reference.max, 1e-7);
  EXPECT_NEAR(e.p95, reference.p95, 1e-9);

  // Through a binary STL (float coordinates) and back.
  br::testing::TempDir dir;
  br::write_mesh(dir.file("r.stl"), level.relief);
  const br::AppearanceError read =
      br::appearance_error(br::relief_top_surface(br::read_mesh(dir.file("r.stl")),
                                                  br::ReliefFrame{level.xy_scale, level.z_scale}),
                           image);
  EXPECT_EQ(read.pixels, reference.pixels);
  EXPECT_NEAR(read.mean, reference.mean, 1e-3);
  EXPECT_NEAR(read.p95, reference.p95, 1e-3);
}

TEST(Appearance, TheFrameOfAWrittenReliefIsFittedFromItsExtent) {
  const br::NormalImage image = br::render_analytic_normals(br::spherical_cap(), 90, 70);
  for (bool cutout : {false, true}) {
    for (br::MeshMode mode : {br::MeshMode::Adaptive, br::MeshMode::Full, br::MeshMode::Error}) {
      br::ReliefOptions o;
      o.mesh = mode;
      o.cutout = cutout;
      if (mode == br::MeshMode::Error) o.max_error_fraction = 0.01;
      o.scale.width_mm = 37;
      o.solid = true;
      const br::ReliefLevel level = br::make_relief(image, o).levels[0];
      br::testing::TempDir dir;
      br::write_mesh(dir.file("r.stl"), level.relief);
      const br::ReliefMesh written = br::read_mesh(dir.file("r.stl"));
      const br::ReliefFrame frame =
          br::fit_relief_frame(written, image.foreground, image.width, image.height);
      EXPECT_NEAR(frame.xy_scale, level.xy_scale, 1e-6 * level.xy_scale)
          << "cutout " << cutout << " mode " << br::mesh_mode_name(mode);
      // A width alone scales heights like x and y.
      EXPECT_NEAR(frame.z_scale, level.z_scale, 1e-6 * level.z_scale);
    }
  }
}

TEST(Appearance, AFrameThatFitsNoPixelGridIsRefused) {
  br::ReliefMesh m = plane(8, 0.1, 0);
  m.vertices.col(0).array() += 0.3;  // moved, not only scaled
  EXPECT_THROW(br::fit_relief_frame(m, std::vector<std::uint8_t>(64, 1), 8, 8),
               br::InvalidInputError);
  br::ReliefMesh down = plane(8, 0.1, 0);
  down.triangles.col(1).swap(down.triangles.col(2));  // both facets face down
  EXPECT_THROW(br::relief_top_surface(down), br::InvalidInputError);
  EXPECT_THROW(br::relief_top_surface(plane(8, 0, 0), br::ReliefFrame{0, 1}),
               br::InvalidInputError);
}

TEST(Appearance, TheBestHeightScaleUndoesAHeightRescale) {
  const br::NormalImage image = br::render_analytic_normals(br::sine_patch(), 64, 64);
  br::ReliefMesh relief = br::make_relief(image, full_options(0.0)).levels[0].relief;
  const double s0 = br::best_height_scale(relief, image);
  EXPECT_NEAR(s0, 1.0, 0.02);  // the beta = 0 relief already has the field's slopes
  relief.vertices.col(2) *= 2.5;
  EXPECT_NEAR(br::best_height_scale(relief, image), s0 / 2.5, 1e-9);
}

TEST(Appearance, UncoveredObjectPixelsAreCountedNotMeasured) {
  // The plane covers the left half of the image only.
  br::ReliefMesh half = plane(4, 0, 0);
  half.vertices.col(1) *= 2;  // [0, 4] x [0, 8] of an 8 x 8 image
  const br::AppearanceError e = br::appearance_error(half, flat_image(8, {0, 0, 1}));
  EXPECT_EQ(e.pixels, 32u);
  EXPECT_EQ(e.uncovered, 32u);
  EXPECT_TRUE(std::isnan(e.degrees[7]));  // row 0, col 7
  EXPECT_NEAR(e.degrees[0], 0.0, 1e-6);
  br::NormalImage nothing = flat_image(8, {0, 0, 1});
  nothing.foreground.assign(64, 0);
  EXPECT_THROW(br::appearance_error(half, nothing), br::InvalidInputError);
}

TEST(Appearance, MakeReliefStatesItAndTheReportCarriesIt) {
  const br::NormalImage image = br::render_analytic_normals(br::spherical_cap(), 80, 80);
  br::ReliefOptions o;
  o.scale.width_mm = 50;
  o.scale.height = 3;
  o.solid = true;
  EXPECT_FALSE(br::make_relief(image, o).levels[0].appearance.has_value());  // on request only
  o.measure_appearance = true;
  const br::ReliefResult result = br::make_relief(image, o);
  const br::ReliefLevel& level = result.levels[0];
  ASSERT_TRUE(level.appearance.has_value());
  EXPECT_TRUE(level.appearance->degrees.empty());  // no per-pixel field kept
  const br::AppearanceError written = br::appearance_error(
      br::relief_top_surface(level.relief, {level.xy_scale, level.z_scale}), image);
  EXPECT_NEAR(level.appearance->mean, written.mean, 1e-9);
  EXPECT_NEAR(level.appearance->p95, written.p95, 1e-9);
  EXPECT_EQ(level.appearance->pixels, written.pixels);
  const nlohmann::json report = nlohmann::json::parse(br::relief_report_json(result, 0, o));
  EXPECT_DOUBLE_EQ(report["appearance_error"]["mean"].get<double>(), level.appearance->mean);
  EXPECT_EQ(report["appearance_error"]["units"], "degrees");
  EXPECT_TRUE(report["seconds"].contains("appearance"));
}
