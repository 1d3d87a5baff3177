// make_relief and ReliefSession: the pipeline as a library call, checked in-process.
#include <gtest/gtest.h>

#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "basrelief/geometry.h"
#include "basrelief/pipeline.h"
#include "basrelief/render.h"
#include "basrelief/report.h"
#include "test_helpers.h"

namespace br = basrelief;

namespace {

const br::NormalImage& medallion() {
  static const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 160, 160);
  return image;
}

double range(const Eigen::VectorXd& v) { return v.maxCoeff() - v.minCoeff(); }

// Heights of a level at every pixel centre, in pixel units.
std::vector<double> pixel_heights(const br::ReliefLevel& level, int w, int h) {
  return br::sample_heights_at_pixels(br::lift(level.planar, level.heights), w, h);
}

std::vector<double> full_resolution_heights(const br::NormalImage& image,
                                            const br::ReliefParams& params) {
  const Eigen::VectorXd z = br::reconstruct_heights(br::full_grid_mesh(image), params);
  return {z.data(), z.data() + z.size()};
}

}  // namespace

TEST(Pipeline, FullModeIsTheGridSolve) {
  br::ReliefOptions options;
  options.mesh = br::MeshMode::Full;
  const br::ReliefResult result = br::make_relief(medallion(), options);
  ASSERT_EQ(result.levels.size(), 1u);
  const br::ReliefLevel& level = result.levels[0];
  const Eigen::VectorXd expected =
      br::reconstruct_heights(br::full_grid_mesh(medallion()), options.params);
  ASSERT_EQ(level.heights.size(), expected.size());
  EXPECT_LE((level.heights - expected).cwiseAbs().maxCoeff(), 1e-9 * range(expected));
  EXPECT_EQ(level.stats.facets, 2u * 159 * 159);
  EXPECT_DOUBLE_EQ(level.stats.facet_ratio, 1.0);
  EXPECT_DOUBLE_EQ(level.stats.object_facet_ratio, 1.0);
  ASSERT_TRUE(level.error_vs_full.has_value());
  EXPECT_EQ(level.error_vs_full->rms, 0.0);
  EXPECT_EQ(level.units, "px");
}

// Full and Error modes solve on the pixel grid without its mesh (reconstruct_grid_heights): the
// heights must be the mesh route's bit for bit, with multigrid, cut out or not.
TEST(Pipeline, FullResolutionHeightsAreTheMeshRoutesBitForBit) {
  for (bool cutout : {false, true}) {
    br::ReliefOptions options;
    options.mesh = br::MeshMode::Full;
    options.cutout = cutout;
    options.params.solver = br::SolverKind::Multigrid;
    const br::ReliefResult result = br::make_relief(medallion(), options);
    br::GridMeshOptions grid;
    grid.cutout = cutout;
    const br::PlanarMesh mesh = br::full_grid_mesh(medallion(), grid);
    br::SolveReport report;
    const Eigen::VectorXd expected = br::reconstruct_heights(mesh, options.params, &report);
    const br::ReliefLevel& level = result.levels.at(0);
    EXPECT_EQ(level.solve.solver, "cg-multigrid");
    EXPECT_EQ(level.solve.iterations, report.iterations);
    EXPECT_TRUE(level.heights == expected) << "cutout " << cutout;
    EXPECT_TRUE(level.planar.vertices == mesh.vertices);
    EXPECT_TRUE(level.planar.triangles == mesh.triangles);
    EXPECT_EQ(level.planar.normals.rows(), 0);  // documented: the image's own

    options.mesh = br::MeshMode::Error;
    options.triangles = 3000;
    const br::ReliefResult error = br::make_relief(medallion(), options);
    const Eigen::VectorXd plaque =
        br::reconstruct_heights(br::full_grid_mesh(medallion()), options.params);
    EXPECT_EQ(error.levels.at(0).error_mesh.height_range_px, plaque.maxCoeff() - plaque.minCoeff());
  }
}

// keep_planar_mesh = false gives the planar mesh's arrays to the relief: the relief and every
// figure must be those of a run that keeps it (the object facets are counted on the planar mesh,
// so before it is given away), and the planar mesh is left empty, as documented.
TEST(Pipeline, GivingThePlanarMeshAwayChangesNothingElse) {
  for (br::MeshMode mode : {br::MeshMode::Full, br::MeshMode::Error, br::MeshMode::Adaptive})
    for (bool solid : {false, true}) {
      br::ReliefOptions options;
      options.mesh = mode;
      options.cutout = !solid;
      options.solid = solid;
      if (mode == br::MeshMode::Error) options.triangles = 3000;
      options.levels = {br::DensityLevel{0.5, ""}};
      const br::ReliefResult kept = br::make_relief(medallion(), options);
      options.keep_planar_mesh = false;
      const br::ReliefResult given = br::make_relief(medallion(), options);
      const br::ReliefLevel &a = kept.levels.at(0), &b = given.levels.at(0);
      EXPECT_TRUE(a.relief.vertices == b.relief.vertices);
      EXPECT_TRUE(a.relief.triangles == b.relief.triangles);
      EXPECT_TRUE(a.heights == b.heights);
      EXPECT_GT(a.stats.object_facets, 0u);
      EXPECT_EQ(a.stats.object_facets, b.stats.object_facets);
      EXPECT_EQ(a.stats.object_facet_ratio, b.stats.object_facet_ratio);
      EXPECT_EQ(static_cast<std::size_t>(a.planar.triangles.rows()), a.stats.facets);
      EXPECT_EQ(b.planar.vertices.rows(), 0);
      EXPECT_EQ(b.planar.triangles.rows(), 0);
      EXPECT_TRUE(b.planar.fixed.empty());
    }
}

TEST(Pipeline, PeakMemoryEstimateIsLinearAndGrowsWithTheObject) {
  for (br::MeshMode mode : {br::MeshMode::Full, br::MeshMode::Error, br::MeshMode::Adaptive}) {
    br::ReliefOptions options;
    options.mesh = mode;
    const double fixed = static_cast<double>(br::estimate_peak_bytes(1, 1, options, 0));
    const double small = static_cast<double>(br::estimate_peak_bytes(1000, 800, options)) - fixed;
    const double large = static_cast<double>(br::estimate_peak_bytes(4000, 3200, options)) - fixed;
    EXPECT_NEAR(large / small, 16.0, 1e-3);
    // Unknown object: every pixel, the worst case.
    EXPECT_EQ(br::estimate_peak_bytes(1000, 800, options),
              br::estimate_peak_bytes(1000, 800, options, 800000));
    EXPECT_GE(br::estimate_peak_bytes(1000, 800, options, 800000),
              br::estimate_peak_bytes(1000, 800, options, 100000));
    // An 8192 x 8192 panel with a third of it object fits in the 24 GB of the machine measured.
    EXPECT_LT(br::estimate_peak_bytes(8192, 8192, options, 8192 * 8192 / 3), 12e9);
    EXPECT_THROW(br::estimate_peak_bytes(0, 10, options), br::InvalidInputError);
    EXPECT_THROW(br::estimate_peak_bytes(10, 10, options, 101), br::InvalidInputError);
  }
  br::ReliefOptions full;
  full.mesh = br::MeshMode::Full;
  // The solve's unknowns dominate a full-resolution run on a large object.
  EXPECT_GT(br::estimate_peak_bytes(1000, 1000, full, 1000000),
            br::estimate_peak_bytes(1000, 1000, full, 300000));
}

TEST(Pipeline, AdaptiveTriangleBudgetLandsWithinTwoPercent) {
  // At 256 px (the shipped example's size) the outline's anchored sites alone give about 9000
  // facets, so budgets above that are reachable.
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 256, 256);
  for (std::size_t target : {15000u, 40000u}) {
    br::ReliefOptions options;
    options.triangles = target;
    const br::ReliefLevel level = br::make_relief(image, options).levels.at(0);
    EXPECT_NEAR(static_cast<double>(level.stats.facets), static_cast<double>(target),
                0.02 * static_cast<double>(target))
        << "target " << target << " after " << level.resample_rounds << " meshings";
    EXPECT_GE(level.resample_rounds, 1);
    EXPECT_TRUE(level.warnings.empty());
  }
  // Below what the outline needs: the closest mesh, and a warning that says so (issue 13: it
  // used to be silent).
  br::ReliefOptions options;
  options.triangles = 10;
  const br::ReliefLevel level = br::make_relief(image, options).levels.at(0);
  EXPECT_GT(level.stats.facets, 1000u);
  ASSERT_EQ(level.warnings.size(), 1u);
  EXPECT_NE(level.warnings[0].find("asked for 10 triangles"), std::string::npos);
}

TEST(Pipeline, ErrorModeMeetsItsBoundInOutputUnits) {
  // 0.02 mm on a relief 80 mm wide and 4 mm high: the written heights (mm) stay within 0.02 mm
  // of the full-resolution relief scaled the same way, at every pixel centre.
  br::ReliefOptions options;
  options.mesh = br::MeshMode::Error;
  options.scale.width_mm = 80;
  options.scale.height = 4;
  options.max_error = 0.02;
  const br::ReliefLevel level = br::make_relief(medallion(), options).levels.at(0);
  const std::vector<double> full = full_resolution_heights(medallion(), options.params);
  const double top = *std::max_element(full.begin(), full.end());
  EXPECT_NEAR(level.z_scale, 4.0 / top, 1e-12);
  EXPECT_NEAR(level.z_max, 4.0, 1e-9);
  const std::vector<double> got = pixel_heights(level, 160, 160);
  double worst_mm = 0;
  for (std::size_t i = 0; i < got.size(); ++i)
    worst_mm = std::max(worst_mm, std::abs(got[i] - full[i]) * level.z_scale);
  EXPECT_LE(worst_mm, 0.02 + 1e-9);
  EXPECT_GT(worst_mm, 0.005);  // the bound is used, not a full-resolution mesh
  EXPECT_LE(level.error_mesh.max_error_px * level.z_scale, 0.02);
  EXPECT_LT(level.stats.facets, level.stats.full_facets / 2);
  ASSERT_TRUE(level.error_vs_full.has_value());
  // The same bound as a fraction of the object's height range.
  EXPECT_LE(level.error_vs_full->max * level.error_vs_full->reference_range * level.z_scale,
            0.02 + 1e-9);
}

TEST(Pipeline, ErrorModeOnACutoutWithAWidthKeepsTheBoundInMillimetres) {
  // The cut-out's width is only known after meshing; the bound must still hold in mm.
  br::ReliefOptions options;
  options.mesh = br::MeshMode::Error;
  options.cutout = true;
  options.scale.width_mm = 50;
  options.max_error = 0.01;
  const br::ReliefLevel level = br::make_relief(medallion(), options).levels.at(0);
  const std::vector<double> full = full_resolution_heights(medallion(), options.params);
  const double extent =
      level.relief.vertices.col(0).maxCoeff() - level.relief.vertices.col(0).minCoeff();
  EXPECT_NEAR(extent, 50.0, 1e-9);
  const std::vector<double> got = pixel_heights(level, 160, 160);
  double worst_mm = 0;
  for (std::size_t i = 0; i < got.size(); ++i)
    if (medallion().foreground[i])
      worst_mm = std::max(worst_mm, std::abs(got[i] - full[i]) * level.xy_scale);
  EXPECT_LE(worst_mm, 0.01 + 1e-9);
}

TEST(Pipeline, LevelsAreNamedAndCoarsenWithK) {
  br::ReliefOptions options;
  options.levels = {br::parse_density_level("1/2"), br::parse_density_level("5/9"),
                    br::parse_density_level("5/7")};
  const br::ReliefResult result = br::make_relief(medallion(), options);
  ASSERT_EQ(result.levels.size(), 3u);
  EXPECT_EQ(result.levels[0].name, "1_2");
  EXPECT_EQ(result.levels[1].name, "5_9");
  EXPECT_EQ(result.levels[2].name, "5_7");
  EXPECT_DOUBLE_EQ(result.levels[1].k, 5.0 / 9.0);
  EXPECT_GT(result.levels[0].stats.facets, result.levels[1].stats.facets);
  EXPECT_GT(result.levels[1].stats.facets, result.levels[2].stats.facets);
  // A single level carries no name: its outputs get no suffix.
  EXPECT_EQ(br::make_relief(medallion()).levels.at(0).name, "");
  EXPECT_THROW(br::parse_density_level("-1"), br::InvalidInputError);
  EXPECT_THROW(br::parse_density_level("a/b"), br::InvalidInputError);
}

TEST(Pipeline, CutoutFacetRatiosCompareWithTheCutoutGridInEveryMode) {
  br::GridMeshOptions cut;
  cut.cutout = true;
  const br::GridFacetCount grid = br::count_grid_facets(medallion(), cut);
  ASSERT_LT(grid.facets, 2u * 159 * 159);
  for (br::MeshMode mode : {br::MeshMode::Full, br::MeshMode::Adaptive, br::MeshMode::Error}) {
    br::ReliefOptions options;
    options.mesh = mode;
    options.cutout = true;
    if (mode == br::MeshMode::Error) options.max_error_fraction = 0.005;
    const br::ReliefLevel level = br::make_relief(medallion(), options).levels.at(0);
    SCOPED_TRACE(br::mesh_mode_name(mode));
    EXPECT_EQ(level.stats.full_facets, grid.facets);
    EXPECT_EQ(level.stats.full_object_facets, grid.object_facets);
    EXPECT_EQ(level.stats.object_facets, br::count_object_facets(level.planar));
    EXPECT_DOUBLE_EQ(level.stats.facet_ratio,
                     static_cast<double>(level.stats.facets) / static_cast<double>(grid.facets));
    if (mode == br::MeshMode::Full) {
      EXPECT_EQ(level.stats.facets, grid.facets);
    } else {
      EXPECT_LT(level.stats.object_facet_ratio, 0.95);
    }
    // Every facet of a cut-out touches the object.
    EXPECT_EQ(level.stats.object_facets, level.stats.facets);
  }
}

TEST(Pipeline, SolidAndScaleAreApplied) {
  br::ReliefOptions options;
  options.mesh = br::MeshMode::Full;
  options.scale.width_mm = 80;
  options.scale.height = 4;
  options.solid = true;
  options.base = 2;
  const br::ReliefLevel level = br::make_relief(medallion(), options).levels.at(0);
  EXPECT_TRUE(br::count_edge_uses(level.relief.triangles).closed_manifold());
  EXPECT_NEAR(level.relief.vertices.col(0).maxCoeff() - level.relief.vertices.col(0).minCoeff(),
              80.0, 1e-9);
  EXPECT_NEAR(level.relief.vertices.col(2).maxCoeff(), 4.0, 1e-9);
  EXPECT_NEAR(level.relief.vertices.col(2).minCoeff(), level.z_min - 2.0, 1e-9);
  EXPECT_GT(br::signed_volume(level.relief), 0);
  EXPECT_EQ(level.stats.solid_facets, static_cast<std::size_t>(level.relief.triangles.rows()));
  EXPECT_EQ(level.units, "mm");
  // Heights stay in pixels beside the written mesh.
  EXPECT_NEAR(level.heights.maxCoeff() * level.z_scale, 4.0, 1e-9);
}

TEST(Pipeline, CompareWithFullStatesTheAdaptiveError) {
  br::ReliefOptions options;
  EXPECT_FALSE(br::make_relief(medallion(), options).levels.at(0).error_vs_full.has_value());
  options.compare_with_full = true;
  const br::ReliefResult result = br::make_relief(medallion(), options);
  const br::ReliefLevel& level = result.levels.at(0);
  ASSERT_TRUE(level.error_vs_full.has_value());
  const std::vector<double> full = full_resolution_heights(medallion(), options.params);
  const std::vector<double> got = pixel_heights(level, 160, 160);
  double lo = 1e300, hi = -1e300;
  for (std::size_t i = 0; i < full.size(); ++i)
    if (medallion().foreground[i]) {
      lo = std::min(lo, full[i]);
      hi = std::max(hi, full[i]);
    }
  const double rms = br::testing::rms_difference(got, full, medallion().foreground) / (hi - lo);
  EXPECT_NEAR(level.error_vs_full->rms, rms, 1e-9);
  EXPECT_GT(rms, 0);
  EXPECT_LT(rms, 0.02);
}

TEST(Pipeline, PixelTargetsBringAdaptiveReliefsCloserToFullResolution) {
  // Measured on renders and photometric maps: 30-45% lower RMS against the full relief than the
  // paper's vertex-normal average, at the same mesh (FacetTarget::Pixels).
  br::ReliefOptions options;
  options.compare_with_full = true;
  const br::ReliefLevel pixels = br::make_relief(medallion(), options).levels.at(0);
  options.params.facet_target = br::FacetTarget::Vertices;
  const br::ReliefLevel vertices = br::make_relief(medallion(), options).levels.at(0);
  ASSERT_EQ(pixels.planar.triangles, vertices.planar.triangles);  // the same mesh
  EXPECT_LT(pixels.error_vs_full->rms, 0.85 * vertices.error_vs_full->rms);
}

TEST(Pipeline, SameOptionsSameRelief) {
  br::ReliefOptions options;
  options.triangles = 8000;
  const br::ReliefLevel a = br::make_relief(medallion(), options).levels.at(0);
  const br::ReliefLevel b = br::make_relief(medallion(), options).levels.at(0);
  EXPECT_TRUE(a.relief.vertices == b.relief.vertices);
  EXPECT_TRUE(a.relief.triangles == b.relief.triangles);
  options.seed = 2;
  const br::ReliefLevel c = br::make_relief(medallion(), options).levels.at(0);
  EXPECT_FALSE(a.planar.vertices.rows() == c.planar.vertices.rows() &&
               a.planar.vertices == c.planar.vertices);
}

// The image given away (NormalImage&&) gets its normals freed before the solve: the same reliefs,
// bit for bit, in every mode; the normals kept where the appearance is still to be measured.
TEST(Pipeline, AnImageGivenAwayMakesTheSameReliefAndLosesItsNormals) {
  br::ReliefOptions adaptive;
  adaptive.levels = {br::parse_density_level("1/2"), br::parse_density_level("5/9")};
  br::ReliefOptions full;
  full.mesh = br::MeshMode::Full;
  br::ReliefOptions error;
  error.mesh = br::MeshMode::Error;
  error.max_error_fraction = 0.01;
  br::ReliefOptions measured = adaptive;
  measured.measure_appearance = true;
  for (const br::ReliefOptions* options : {&adaptive, &full, &error, &measured}) {
    const br::ReliefResult kept = br::make_relief(medallion(), *options);
    br::NormalImage given = medallion();
    const br::ReliefResult spent = br::make_relief(std::move(given), *options);
    ASSERT_EQ(kept.levels.size(), spent.levels.size());
    for (std::size_t i = 0; i < kept.levels.size(); ++i) {
      EXPECT_TRUE(kept.levels[i].relief.vertices == spent.levels[i].relief.vertices);
      EXPECT_TRUE(kept.levels[i].relief.triangles == spent.levels[i].relief.triangles);
    }
    EXPECT_EQ(given.width, medallion().width);
    EXPECT_EQ(given.foreground, medallion().foreground);
    if (options == &measured) {
      EXPECT_EQ(given.normals.size(), medallion().pixel_count());
    } else if (options != &error) {  // error mode's planar mesh takes its normals after the solve
      EXPECT_TRUE(given.normals.empty());
    }
  }
}

TEST(Pipeline, BadOptionsNameTheirParameter) {
  const std::vector<std::pair<std::string, std::function<void(br::ReliefOptions&)>>> cases = {
      {"beta", [](auto& o) { o.params.beta = -1; }},
      {"beta", [](auto& o) { o.params.beta = std::numeric_limits<double>::infinity(); }},
      {"delta", [](auto& o) { o.params.delta = std::nan(""); }},
      {"max_slope", [](auto& o) { o.params.max_slope = 0; }},
      {"density_scale", [](auto& o) { o.density_scale = 0; }},
      {"cvt_iterations", [](auto& o) { o.cvt_iterations = -1; }},
      {"levels", [](auto& o) { o.levels.clear(); }},
      {"triangles", [](auto& o) { o.triangles = 1; }},
      {"triangles",
       [](auto& o) {
         o.mesh = br::MeshMode::Full;
         o.triangles = 100;
       }},
      {"max_error", [](auto& o) { o.max_error = 0.1; }},
      {"max_error", [](auto& o) { o.mesh = br::MeshMode::Error; }},
      {"scale.height", [](auto& o) { o.scale.height = -1; }},
      {"scale.width_mm", [](auto& o) { o.scale.width_mm = std::nan(""); }},
      {"base", [](auto& o) { o.base = 2; }},
      // Found by trying hostile values (issue 9): each used to give a wrong answer, not an error.
      {"canny_low", [](auto& o) { o.features.canny_low = std::nan(""); }},
      {"canny_high", [](auto& o) { o.features.canny_high = std::nan(""); }},
      {"canny_low",
       [](auto& o) {
         o.features.canny_low = 0.5;
         o.features.canny_high = 0.1;
       }},
      {"scale.height", [](auto& o) { o.scale.height = 1e308; }},
      {"delta", [](auto& o) { o.params.delta = 1e308; }},
      {"triangles", [](auto& o) { o.triangles = 10'000'000; }},
      {"triangles",
       [](auto& o) {
         o.mesh = br::MeshMode::Error;
         o.triangles = 10'000'000;
       }},
  };
  for (const auto& [parameter, spoil] : cases) {
    br::ReliefOptions options;
    spoil(options);
    try {
      br::make_relief(medallion(), options);
      ADD_FAILURE() << parameter << ": no error";
    } catch (const br::InvalidInputError& e) {
      EXPECT_EQ(e.parameter(), parameter) << e.what();
      EXPECT_EQ(std::string(e.what()).find("--"), std::string::npos) << e.what();
    }
  }
  br::NormalImage empty = medallion();
  std::fill(empty.foreground.begin(), empty.foreground.end(), 0);
  EXPECT_THROW(br::make_relief(empty), br::InvalidInputError);
}

TEST(Pipeline, AHugeDensityScaleIsBoundedByThePixels) {
  // Regression (issue 9): a density scale of 1e6 asked for ~1e10 sites and took 10+ GB. The free
  // sites are now capped at the free pixels, so the mesh is at most about the pixel grid.
  br::ReliefOptions options;
  options.density_scale = 1e6;
  options.cvt_iterations = 0;
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 64, 64);
  const br::ReliefLevel level = br::make_relief(image, options).levels.at(0);
  EXPECT_LE(level.adaptive.sites, 64u * 64u);
  EXPECT_GT(level.adaptive.sites, 64u * 64u / 2);
}

TEST(Pipeline, ProgressBracketsEveryStage) {
  std::map<std::string, std::vector<double>> heard;
  br::ReliefOptions options;
  options.progress = [&](const std::string& stage, double f) { heard[stage].push_back(f); };
  br::make_relief(medallion(), options);
  options.mesh = br::MeshMode::Error;
  options.max_error_fraction = 0.001;
  br::make_relief(medallion(), options);
  for (const char* stage : {"features", "distance", "resample", "solve", "error mesh"}) {
    ASSERT_TRUE(heard.count(stage)) << stage;
    const std::vector<double>& f = heard[stage];
    EXPECT_EQ(f.front(), 0.0) << stage;
    EXPECT_EQ(f.back(), 1.0) << stage;
    for (double x : f) EXPECT_TRUE(x >= 0 && x <= 1) << stage;
  }
  EXPECT_GT(heard["resample"].size(), 3u);  // seeding, Lloyd and Delaunay steps in between
}

TEST(Pipeline, ReportIsVersionedJsonOfTheResult) {
  br::ReliefOptions options;
  options.mesh = br::MeshMode::Error;
  options.triangles = 5000;
  const br::ReliefResult result = br::make_relief(medallion(), options);
  br::ReportContext context;
  context.output_path = "relief.stl";
  context.bytes_written = {{"mesh", 1234}};
  context.seconds_after = {{"write", 0.5}};
  const nlohmann::json report =
      nlohmann::json::parse(br::relief_report_json(result, 0, options, context));
  EXPECT_EQ(report["schema_version"], br::kReportSchemaVersion);
  EXPECT_EQ(report["mesh"]["mode"], "error");
  EXPECT_EQ(report["mesh"]["facets"], result.levels[0].stats.facets);
  EXPECT_EQ(report["mesh"]["triangle_budget"], 5000);
  EXPECT_EQ(report["bytes_written"]["mesh"], 1234);
  EXPECT_EQ(report["seconds"]["write"], 0.5);
  EXPECT_TRUE(report["seconds"].contains("full_solve"));
  EXPECT_EQ(report["output"], "relief.stl");
  EXPECT_THROW(br::relief_report_json(result, 1, options), br::InvalidInputError);
}

// --- ReliefSession ----------------------------------------------------------------------------

namespace {

// The medallion with its normals tilted a little toward +x inside a disc: an edit.
br::NormalImage edited(const br::NormalImage& image) {
  br::NormalImage out = image;
  for (int r = 0; r < image.height; ++r)
    for (int c = 0; c < image.width; ++c) {
      const double dx = c - 60.0, dy = r - 70.0;
      if (dx * dx + dy * dy > 20 * 20 || !image.foreground[image.index(c, r)]) continue;
      Eigen::Vector3f& n = out.normals[image.index(c, r)];
      n = (n + Eigen::Vector3f(0.3f, 0, 0)).normalized();
    }
  return out;
}

}  // namespace

TEST(Session, NewNormalsResolveWithoutRefactoringAndMatchAFreshRelief) {
  for (br::MeshMode mode : {br::MeshMode::Full, br::MeshMode::Error}) {
    SCOPED_TRACE(br::mesh_mode_name(mode));
    br::ReliefOptions options;
    options.mesh = mode;
    if (mode == br::MeshMode::Error) options.max_error_fraction = 0.002;
    br::ReliefSession session(medallion(), options);
    EXPECT_TRUE(session.last_update().refactored);
    const br::NormalImage changed = edited(medallion());
    const br::ReliefLevel& level = session.set_normals(changed.normals);
    EXPECT_FALSE(session.last_update().refactored);
    EXPECT_FALSE(session.last_update().remeshed);
    const br::ReliefLevel fresh = br::make_relief(changed, options).levels.at(0);
    ASSERT_EQ(level.relief.vertices.rows(), fresh.relief.vertices.rows());
    EXPECT_LE((level.relief.vertices - fresh.relief.vertices).cwiseAbs().maxCoeff(),
              1e-9 * range(fresh.heights));
    EXPECT_TRUE(level.relief.triangles == fresh.relief.triangles);
  }
}

TEST(Session, AdaptiveKeepsItsMeshUntilRemeshed) {
  br::ReliefOptions options;
  br::ReliefSession session(medallion(), options);
  const br::PlanarMesh before = session.level().planar;
  const Eigen::VectorXd heights_before = session.level().heights;
  const br::NormalImage changed = edited(medallion());
  const br::ReliefLevel& level = session.set_normals(changed.normals);
  EXPECT_TRUE(level.planar.vertices == before.vertices);
  // The heights are those of the kept mesh with the new normals sampled at its vertices.
  br::PlanarMesh expected_mesh = before;
  for (Eigen::Index v = 0; v < before.vertices.rows(); ++v)
    if (!before.fixed[static_cast<std::size_t>(v)])
      expected_mesh.normals.row(v) =
          br::sample_normal(changed, before.vertices(v, 0), before.vertices(v, 1)).transpose();
  // Its facets' targets from the new image's pixels (FacetTarget::Pixels, the default).
  br::BlendingSolver solver(expected_mesh, options.params);
  const Eigen::VectorXd expected =
      solver.solve(br::facet_target_slopes(expected_mesh, changed, options.params.max_slope),
                   options.params.delta);
  EXPECT_LE((level.heights - expected).cwiseAbs().maxCoeff(), 1e-9 * range(expected));
  // The edit moved the relief.
  EXPECT_GT((level.heights - heights_before).cwiseAbs().maxCoeff(), 0.01 * range(expected));
  session.remesh();
  EXPECT_TRUE(session.last_update().remeshed);
  const br::ReliefLevel fresh = br::make_relief(changed, options).levels.at(0);
  EXPECT_TRUE(session.level().planar.vertices == fresh.planar.vertices);
}

TEST(Session, OptionsRebuildOnlyWhatTheyChange) {
  br::ReliefOptions options;
  options.mesh = br::MeshMode::Full;
  br::ReliefSession session(medallion(), options);
  const double top = session.level().heights.maxCoeff();

  options.params.delta = 30;
  session.set_options(options);
  EXPECT_FALSE(session.last_update().refactored);
  EXPECT_GT(session.level().heights.maxCoeff(), top);

  options.scale.height = 4;
  session.set_options(options);
  EXPECT_FALSE(session.last_update().refactored);
  EXPECT_NEAR(session.level().relief.vertices.col(2).maxCoeff(), 4.0, 1e-9);

  options.params.beta = 0.5;
  session.set_options(options);
  EXPECT_TRUE(session.last_update().refactored);
  EXPECT_FALSE(session.last_update().remeshed);
  const br::ReliefLevel fresh = br::make_relief(medallion(), options).levels.at(0);
  EXPECT_LE((session.level().heights - fresh.heights).cwiseAbs().maxCoeff(),
            1e-9 * range(fresh.heights));

  options.cutout = true;
  session.set_options(options);
  EXPECT_TRUE(session.last_update().remeshed);
  EXPECT_EQ(session.level().stats.facets,
            br::make_relief(medallion(), options).levels[0].stats.facets);

  br::ReliefOptions bad = options;
  bad.params.beta = -1;
  EXPECT_THROW(session.set_options(bad), br::InvalidInputError);
  EXPECT_DOUBLE_EQ(session.options().params.beta, 0.5);  // unchanged by the refused update
  EXPECT_THROW(session.set_normals({}), br::InvalidInputError);
}

TEST(Session, ANewForegroundRemeshes) {
  br::ReliefOptions options;
  options.mesh = br::MeshMode::Full;
  br::ReliefSession session(medallion(), options);
  br::NormalImage erased = medallion();
  for (int r = 0; r < 40; ++r)
    for (int c = 0; c < 160; ++c) erased.foreground[erased.index(c, r)] = 0;
  session.set_image(erased);
  EXPECT_TRUE(session.last_update().remeshed);
  const br::ReliefLevel fresh = br::make_relief(erased, options).levels.at(0);
  EXPECT_LE((session.level().heights - fresh.heights).cwiseAbs().maxCoeff(),
            1e-9 * range(fresh.heights));
  // Erased pixels are background: height 0.
  for (int c = 0; c < 160; ++c) EXPECT_EQ(session.level().heights[erased.index(c, 10)], 0.0);
}

namespace {

// What every front end leaves to the library's defaults (the command line and the studio build
// the same relief from the same choices through these).
TEST(FrontEndDefaults, ErrorBoundAndMillimetreWidth) {
  br::ReliefOptions error;
  error.mesh = br::MeshMode::Error;
  br::apply_front_end_defaults(error, false);
  EXPECT_EQ(error.max_error_fraction, br::kDefaultMaxErrorFraction);
  EXPECT_EQ(error.scale.width_mm, 0);
  // A bound or a budget given: left alone.
  br::ReliefOptions budget;
  budget.mesh = br::MeshMode::Error;
  budget.triangles = 500;
  br::apply_front_end_defaults(budget, true);
  EXPECT_EQ(budget.max_error_fraction, 0);
  EXPECT_EQ(budget.scale.width_mm, br::kDefaultWidthMm);
  br::ReliefOptions given;
  given.mesh = br::MeshMode::Error;
  given.max_error = 0.3;
  given.scale.width_mm = 42;
  br::apply_front_end_defaults(given, true);
  EXPECT_EQ(given.max_error_fraction, 0);
  EXPECT_EQ(given.scale.width_mm, 42);
  // Adaptive has no bound to default.
  br::ReliefOptions adaptive;
  br::apply_front_end_defaults(adaptive, false);
  EXPECT_EQ(adaptive.max_error_fraction, 0);
  EXPECT_TRUE(br::is_millimetre_format(br::MeshFormat::Stl));
  EXPECT_TRUE(br::is_millimetre_format(br::MeshFormat::ThreeMf));
  EXPECT_FALSE(br::is_millimetre_format(br::MeshFormat::Ply));
  EXPECT_FALSE(br::is_millimetre_format(br::MeshFormat::Obj));
}

TEST(FrontEndDefaults, ParsesMeshModesAndEnergies) {
  for (br::MeshMode m : {br::MeshMode::Adaptive, br::MeshMode::Full, br::MeshMode::Error})
    EXPECT_EQ(br::parse_mesh_mode(br::mesh_mode_name(m)), m);
  EXPECT_EQ(br::parse_energy("paper"), br::Energy::Paper);
  EXPECT_EQ(br::parse_energy("gradient"), br::Energy::Gradient);
  try {
    br::parse_mesh_mode("Full");
    ADD_FAILURE() << "accepted";
  } catch (const br::InvalidInputError& e) {
    EXPECT_EQ(e.parameter(), "mesh");
  }
  try {
    br::parse_energy("");
    ADD_FAILURE() << "accepted";
  } catch (const br::InvalidInputError& e) {
    EXPECT_EQ(e.parameter(), "params.energy");
  }
}

}  // namespace
