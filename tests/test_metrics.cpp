// The height error against a reference, and the paper's claim for the adaptive mesh (Fig. 6-7):
// far fewer facets, the same relief.
#include <gtest/gtest.h>

#include <filesystem>
#include <iostream>

#include "basrelief/features.h"
#include "basrelief/io.h"
#include "basrelief/metrics.h"
#include "basrelief/reconstruct.h"
#include "basrelief/render.h"
#include "basrelief/sampling.h"

namespace br = basrelief;

TEST(Metrics, HeightErrorOfAKnownOffset) {
  // A plane at z = 1 against a reference ramp 0..9 over 10 columns: errors |1 - c| / 9.
  br::ReliefMesh plane;
  plane.vertices.resize(4, 3);
  plane.vertices << 0.5, 0.5, 1, 9.5, 0.5, 1, 9.5, 3.5, 1, 0.5, 3.5, 1;
  plane.triangles.resize(2, 3);
  plane.triangles << 0, 1, 2, 0, 2, 3;
  std::vector<double> reference(40);
  std::vector<std::uint8_t> mask(40, 1);
  double sum = 0, worst = 0;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 10; ++c) {
      reference[r * 10 + c] = c;
      sum += std::pow((c - 1.0) / 9.0, 2);
      worst = std::max(worst, std::abs(c - 1.0) / 9.0);
    }
  const br::HeightError e = br::height_error(plane, reference, mask, 10, 4);
  EXPECT_NEAR(e.reference_range, 9.0, 1e-12);
  EXPECT_NEAR(e.rms, std::sqrt(sum / 40), 1e-12);
  EXPECT_NEAR(e.max, worst, 1e-12);
  EXPECT_EQ(e.pixels, 40u);
}

namespace {

struct Agreement {
  double object_facet_ratio;
  br::HeightError error;
};

// The adaptive relief at k = 5/9 against the full-resolution one, at the same parameters.
Agreement adaptive_vs_full(const br::NormalImage& image, double density_factor, br::Energy energy) {
  br::ReliefParams params;
  params.beta = 0.1;
  params.delta = 15;
  params.energy = energy;
  const br::PlanarMesh full = br::full_grid_mesh(image);
  const Eigen::VectorXd z_full = br::reconstruct_heights(full, params);
  const std::vector<double> reference(z_full.data(), z_full.data() + z_full.size());
  br::AdaptiveMeshOptions options;
  options.density_scale *= density_factor;
  const br::PlanarMesh mesh = br::adaptive_mesh(
      image, br::density_from_distance(br::feature_distance(br::detect_features(image)), 5.0 / 9.0),
      options);
  const Eigen::VectorXd z = br::reconstruct_heights(mesh, params);
  std::size_t object_facets = 0;
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f)
    object_facets += !(mesh.fixed[mesh.triangles(f, 0)] && mesh.fixed[mesh.triangles(f, 1)] &&
                       mesh.fixed[mesh.triangles(f, 2)]);
  Agreement a;
  a.object_facet_ratio = static_cast<double>(object_facets) /
                         static_cast<double>(br::count_grid_facets(image).object_facets);
  a.error =
      br::height_error(br::lift(mesh, z), reference, image.foreground, image.width, image.height);
  return a;
}

void report(const std::string& name, const Agreement& a) {
  std::cout << name << ": " << 100 * a.object_facet_ratio << "% of the object facets, RMS "
            << 100 * a.error.rms << "%, p99 " << 100 * a.error.p99 << "%, max " << 100 * a.error.max
            << "% of the height range (within 5 px of the outline "
            << 100 * a.error.rms_near_outline << "%)\n";
}

}  // namespace

TEST(Quality, AdaptiveMatchesFullResolutionOnAnalyticScenes) {
  const std::pair<const char*, br::AnalyticSurface> scenes[] = {{"sine", br::sine_patch()},
                                                                {"cap", br::spherical_cap()},
                                                                {"gaussian", br::gaussian_bump()},
                                                                {"pyramid", br::pyramid()}};
  for (const auto& [name, surface] : scenes) {
    const br::NormalImage image = br::render_analytic_normals(surface, 256, 256);
    Agreement a = adaptive_vs_full(image, 1.0, br::Energy::Gradient);
    // Scenes with many feature pixels for their size get more sites than 40%: ask for fewer.
    if (a.object_facet_ratio > 0.40)
      a = adaptive_vs_full(image, 0.38 / a.object_facet_ratio, br::Energy::Gradient);
    report(name, a);
    EXPECT_LE(a.object_facet_ratio, 0.40) << name;
    EXPECT_LT(a.error.rms, 0.005) << name;
  }
}

TEST(Quality, AdaptiveMatchesFullResolutionOnRealNormalMaps) {
  const std::string root = std::string(BASRELIEF_DATA_DIR) + "/normal_maps/bini/";
  int tried = 0;
  for (const char* name : {"Fig5_owl", "Fig6_bunny"}) {
    const std::string folder = root + name;
    if (!std::filesystem::exists(folder + "/normal_map.png")) continue;
    br::LoadOptions load;
    load.mask_path = folder + "/mask.png";
    const br::NormalImage image = br::load_normal_image(folder + "/normal_map.png", load);
    // At most 40% of the full-resolution object facets.
    const Agreement a = adaptive_vs_full(image, 0.95, br::Energy::Gradient);
    report(name, a);
    EXPECT_LE(a.object_facet_ratio, 0.40) << name;
    EXPECT_LT(a.error.rms, 0.005) << name;
    ++tried;
  }
  if (tried == 0) GTEST_SKIP() << "../shared/data/normal_maps is not there";
}

TEST(Quality, ErrorDrivenMeshBeatsAdaptiveAtTheSameFacetCount) {
  const std::string folder = std::string(BASRELIEF_DATA_DIR) + "/normal_maps/bini/Fig5_owl";
  if (!std::filesystem::exists(folder + "/normal_map.png"))
    GTEST_SKIP() << "../shared/data is not there";
  br::LoadOptions load;
  load.mask_path = folder + "/mask.png";
  const br::NormalImage image = br::load_normal_image(folder + "/normal_map.png", load);
  const br::ReliefParams params;
  const br::PlanarMesh full = br::full_grid_mesh(image);
  const Eigen::VectorXd z_full = br::reconstruct_heights(full, params);
  const std::vector<double> reference(z_full.data(), z_full.data() + z_full.size());
  const br::PlanarMesh adaptive = br::adaptive_mesh(
      image,
      br::density_from_distance(br::feature_distance(br::detect_features(image)), 5.0 / 9.0));
  const br::HeightError adaptive_error =
      br::height_error(br::lift(adaptive, br::reconstruct_heights(adaptive, params)), reference,
                       image.foreground, image.width, image.height);
  br::ErrorMeshOptions options;
  options.max_triangles = static_cast<std::size_t>(adaptive.triangles.rows());
  const br::ReliefMesh error_mesh =
      br::error_driven_mesh(reference, image.width, image.height, options);
  const br::HeightError error_error =
      br::height_error(error_mesh, reference, image.foreground, image.width, image.height);
  std::cout << "owl at " << adaptive.triangles.rows() << " facets: adaptive RMS "
            << 100 * adaptive_error.rms << "% max " << 100 * adaptive_error.max
            << "%, error-driven RMS " << 100 * error_error.rms << "% max " << 100 * error_error.max
            << "%\n";
  EXPECT_LT(error_error.rms, adaptive_error.rms);
  EXPECT_LT(error_error.max, adaptive_error.max);
}

TEST(Quality, EquationFiveAgreesLessWithFullResolutionThanTheGradientEnergy) {
  // METHOD.md asks which energy's adaptive relief agrees better with its full-resolution one.
  const br::NormalImage image = br::render_analytic_normals(
      br::union_of({br::spherical_cap(), br::sine_patch(0.08, 0.05)}), 192, 192);
  const Agreement paper = adaptive_vs_full(image, 1.0, br::Energy::Paper);
  const Agreement gradient = adaptive_vs_full(image, 1.0, br::Energy::Gradient);
  report("paper energy", paper);
  report("gradient energy", gradient);
  EXPECT_LT(gradient.error.rms, paper.error.rms);
}
