// The height error against a reference, and the paper's claim for the adaptive mesh (Fig. 6-7):
// far fewer facets, the same relief.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <iostream>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "basrelief/features.h"
#include "basrelief/geometry.h"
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

// The outline band (object pixels within 5 pixels of the background) is measured by hand; it must
// be the one OpenCV's exact Euclidean distance transform gives: on a blob with a hole, notches and
// single background pixels, a reference of 1 on the band and 0 inside makes rms_near_outline 1 and
// rms_interior 0 exactly, and any pixel put on the wrong side moves one of them.
TEST(Metrics, TheOutlineBandIsTheDistanceTransformsWithinFivePixels) {
  const int w = 61, h = 47;
  cv::Mat mask(h, w, CV_8U, cv::Scalar(0));
  cv::circle(mask, {30, 23}, 20, 255, -1);
  cv::circle(mask, {47, 10}, 9, 255, -1);
  cv::circle(mask, {27, 21}, 4, 0, -1);           // a hole
  cv::rectangle(mask, {5, 20}, {12, 22}, 0, -1);  // a notch
  for (const cv::Point p : {cv::Point{40, 30}, cv::Point{18, 12}}) mask.at<uchar>(p) = 0;
  cv::Mat distance;
  cv::distanceTransform(mask, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  std::vector<std::uint8_t> foreground(static_cast<std::size_t>(w) * h);
  std::vector<double> reference(foreground.size(), 0);
  std::size_t band = 0, inside = 0;
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const std::size_t i = static_cast<std::size_t>(r) * w + c;
      foreground[i] = mask.at<uchar>(r, c) ? 1 : 0;
      if (!foreground[i]) continue;
      const bool near = distance.at<float>(r, c) <= 5.0f;
      reference[i] = near ? 1 : 0;
      (near ? band : inside) += 1;
    }
  ASSERT_GT(band, 100u);
  ASSERT_GT(inside, 100u);
  br::ReliefMesh ground;
  ground.vertices.resize(4, 3);
  ground.vertices << 0.5, 0.5, 0, w - 0.5, 0.5, 0, w - 0.5, h - 0.5, 0, 0.5, h - 0.5, 0;
  ground.triangles.resize(2, 3);
  ground.triangles << 0, 1, 2, 0, 2, 3;
  const br::HeightError e = br::height_error(ground, reference, foreground, w, h);
  EXPECT_EQ(e.rms_near_outline, 1.0);
  EXPECT_EQ(e.rms_interior, 0.0);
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

// ---------------------------------------------------------------------------------------------
// Eq. 8: the vertex-to-surface distance

namespace {

// A plaque of n x n quads over [0, n]^2 at heights z(x, y).
br::ReliefMesh grid_surface(int n, const std::function<double(double, double)>& z) {
  br::ReliefMesh m;
  m.vertices.resize((n + 1) * (n + 1), 3);
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) m.vertices.row(j * (n + 1) + i) << i, j, z(i, j);
  m.triangles.resize(2 * n * n, 3);
  int f = 0;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = j * (n + 1) + i, b = a + 1, c = a + n + 2, d = a + n + 1;
      m.triangles.row(f++) << a, b, c;
      m.triangles.row(f++) << a, c, d;
    }
  return m;
}

br::ReliefMesh one_triangle(Eigen::Vector3d a, Eigen::Vector3d b, Eigen::Vector3d c) {
  br::ReliefMesh m;
  m.vertices.resize(3, 3);
  m.vertices << a.transpose(), b.transpose(), c.transpose();
  m.triangles.resize(1, 3);
  m.triangles << 0, 1, 2;
  return m;
}

br::ReliefMesh points(std::initializer_list<Eigen::Vector3d> ps) {
  br::ReliefMesh m;
  m.vertices.resize(static_cast<Eigen::Index>(ps.size()), 3);
  Eigen::Index i = 0;
  for (const Eigen::Vector3d& p : ps) m.vertices.row(i++) = p.transpose();
  return m;
}

double bump(double x, double y) {
  return 3 * std::exp(-((x - 5) * (x - 5) + (y - 5) * (y - 5)) / 8);
}

}  // namespace

TEST(SurfaceDistance, AMeshAgainstItselfIsZero) {
  const br::ReliefMesh m = grid_surface(10, bump);
  const br::SurfaceDistance d = br::surface_distance(m, m);
  ASSERT_EQ(d.per_vertex.size(), 121u);
  EXPECT_LT(d.max, 1e-12);
  EXPECT_LT(d.rms, 1e-12);
  EXPECT_EQ(d.reference_triangles, 200u);
}

TEST(SurfaceDistance, ACopyShiftedAlongZBySIsSAway) {
  const double s = 0.37;
  // A plane: every vertex exactly s from the shifted plane.
  const br::ReliefMesh flat = grid_surface(6, [](double, double) { return 1.0; });
  br::ReliefMesh shifted = flat;
  shifted.vertices.col(2).array() += s;
  const br::SurfaceDistance d = br::surface_distance(flat, shifted);
  EXPECT_NEAR(d.max, s, 1e-12);
  EXPECT_NEAR(d.mean, s, 1e-12);
  EXPECT_NEAR(d.rms, s, 1e-12);
  // A relief: s where it is flat (its ground), less on the slopes, whose nearest point of the
  // shifted copy is across, not straight above.
  const br::ReliefMesh relief = grid_surface(10, bump);
  br::ReliefMesh up = relief;
  up.vertices.col(2).array() += s;
  const br::SurfaceDistance r = br::surface_distance(relief, up);
  EXPECT_NEAR(r.max, s, 1e-9);
  EXPECT_LT(r.mean, s);
  for (double x : r.per_vertex) EXPECT_LE(x, s + 1e-12);
  // Vertex (3, 5) sits on a slope: strictly closer than s.
  EXPECT_LT(r.per_vertex[5 * 11 + 3], 0.95 * s);
}

TEST(SurfaceDistance, AVertexAboveATriangleIsItsPerpendicularDistance) {
  const br::ReliefMesh big = one_triangle({0, 0, 0}, {100, 0, 0}, {0, 100, 0});
  // Above the inside: the height, not the distance to a corner (sqrt(30^2 + 30^2 + 2^2)).
  const br::SurfaceDistance d =
      br::surface_distance(points({{30, 30, 2}, {130, 0, 0}, {50, -3, 4}, {-3, -4, 0}}), big);
  EXPECT_NEAR(d.per_vertex[0], 2.0, 1e-12);
  EXPECT_NEAR(d.per_vertex[1], 30.0, 1e-12);  // beyond a corner: to the corner
  EXPECT_NEAR(d.per_vertex[2], 5.0, 1e-12);   // beside an edge: to the edge (3-4-5)
  EXPECT_NEAR(d.per_vertex[3], 5.0, 1e-12);   // to the corner at the origin
  // A tilted triangle: the perpendicular distance to its plane x + y + z = 30.
  const br::ReliefMesh tilted = one_triangle({30, 0, 0}, {0, 30, 0}, {0, 0, 30});
  const br::SurfaceDistance t =
      br::surface_distance(points({{10, 10, 10 + 3 * std::sqrt(3.0)}}), tilted);
  EXPECT_NEAR(t.max, 3.0, 1e-12);
}

TEST(SurfaceDistance, IsNormalisedByTheReferencesBoundingBoxDiagonal) {
  // The reference's box is 3 x 4 x 12 (diagonal 13); the measured mesh's own box does not count.
  br::ReliefMesh reference = one_triangle({0, 0, 0}, {3, 0, 0}, {0, 4, 0});
  reference.vertices.conservativeResize(4, 3);
  reference.vertices.row(3) << 0, 0, 12;  // unused by any triangle, still in the box
  EXPECT_NEAR(br::bounding_box_diagonal(reference), 13.0, 1e-12);
  const br::SurfaceDistance d =
      br::surface_distance(points({{1, 1, 6.5}, {1, 1, 1.3}, {1000, 1, 0}}), reference);
  EXPECT_NEAR(d.diagonal, 13.0, 1e-12);
  EXPECT_NEAR(d.per_vertex[0], 6.5, 1e-12);
  EXPECT_NEAR(d.max_relative, d.max / 13.0, 1e-15);
  EXPECT_NEAR(d.mean_relative, d.mean / 13.0, 1e-15);
  EXPECT_NEAR(d.rms_relative, d.rms / 13.0, 1e-15);
  EXPECT_NEAR(d.max, std::hypot(997.0, 1.0), 1e-9);  // to the corner (3, 0, 0)
}

TEST(SurfaceDistance, TheSymmetricDistanceIsTheLargerDirection) {
  // A unit square inside a 3 x 1 strip in the same plane: from the square nothing is away, from
  // the strip its far corner (3, 1) is 2 from the square's nearest point (1, 1).
  const br::ReliefMesh square = grid_surface(1, [](double, double) { return 0.0; });
  br::ReliefMesh strip = grid_surface(1, [](double, double) { return 0.0; });
  strip.vertices.col(0) *= 3;
  const br::SymmetricSurfaceDistance s = br::symmetric_surface_distance(square, strip);
  EXPECT_NEAR(s.forward.max, 0.0, 1e-12);
  EXPECT_NEAR(s.backward.max, 2.0, 1e-12);
  EXPECT_EQ(s.max, std::max(s.forward.max, s.backward.max));
  EXPECT_NEAR(s.max_relative, 2.0 / std::sqrt(10.0), 1e-12);  // the strip's diagonal
  const br::SymmetricSurfaceDistance other = br::symmetric_surface_distance(strip, square);
  EXPECT_NEAR(other.max, 2.0, 1e-12);
  EXPECT_NEAR(other.forward.max, 2.0, 1e-12);
}

TEST(SurfaceDistance, APreparedReferenceGivesTheSameNumbersForEveryMesh) {
  const br::ReliefMesh relief = grid_surface(10, bump);
  br::ReliefMesh up = relief;
  up.vertices.col(2).array() += 0.37;
  const br::ReliefMesh tilted = one_triangle({30, 0, 0}, {0, 30, 0}, {0, 0, 30});
  std::optional<br::SurfaceDistanceReference> reference;
  {
    br::ReliefMesh copy = up;  // the reference keeps its own copy: this one goes away
    reference.emplace(copy);
  }
  for (const br::ReliefMesh* from : std::vector<const br::ReliefMesh*>{&relief, &tilted, &up}) {
    const br::SurfaceDistance once = br::surface_distance(*from, up);
    const br::SurfaceDistance again = reference->distance_from(*from);
    EXPECT_EQ(again.per_vertex, once.per_vertex);
    EXPECT_EQ(again.max, once.max);
    EXPECT_EQ(again.rms, once.rms);
    EXPECT_EQ(again.diagonal, once.diagonal);
    EXPECT_EQ(again.max_relative, once.max_relative);
    EXPECT_EQ(again.reference_triangles, once.reference_triangles);
  }
  EXPECT_NEAR(reference->distance_from(relief).max, 0.37, 1e-9);
  EXPECT_THROW(reference->distance_from(br::ReliefMesh{}), br::InvalidInputError);
  EXPECT_THROW(br::SurfaceDistanceReference(points({{0, 0, 0}})), br::InvalidInputError);
}

TEST(SurfaceDistance, BadMeshesAreRefused) {
  const br::ReliefMesh m = grid_surface(2, bump);
  EXPECT_THROW(br::surface_distance(br::ReliefMesh{}, m), br::InvalidInputError);
  EXPECT_THROW(br::surface_distance(m, points({{0, 0, 0}})), br::InvalidInputError);
  // Only a zero-area triangle: nothing to measure against.
  EXPECT_THROW(br::surface_distance(m, one_triangle({0, 0, 0}, {1, 1, 1}, {2, 2, 2})),
               br::InvalidInputError);
  br::ReliefMesh nan = m;
  nan.vertices(0, 2) = std::nan("");
  EXPECT_THROW(br::surface_distance(nan, m), br::InvalidInputError);
  EXPECT_THROW(br::surface_distance(m, nan), br::InvalidInputError);
  br::ReliefMesh bad_index = m;
  bad_index.triangles(0, 0) = 999;
  EXPECT_THROW(br::surface_distance(m, bad_index), br::InvalidInputError);
}

TEST(SurfaceDistance, AnAdaptiveLevelAgainstItsFullResolutionRelief) {
  // The paper's Fig. 7 measure on an analytic scene: small against the height, and no larger
  // than the height error on the grid (a vertical gap bounds the distance to the surface).
  const br::NormalImage image = br::render_analytic_normals(br::spherical_cap(), 128, 128);
  const br::PlanarMesh full = br::full_grid_mesh(image);
  const br::ReliefParams params;
  const Eigen::VectorXd z_full = br::reconstruct_heights(full, params);
  const br::ReliefMesh reference = br::lift(full, z_full);
  const br::PlanarMesh adaptive = br::adaptive_mesh(
      image,
      br::density_from_distance(br::feature_distance(br::detect_features(image)), 5.0 / 9.0));
  const br::ReliefMesh level = br::lift(adaptive, br::reconstruct_heights(adaptive, params));
  const br::SurfaceDistance d = br::surface_distance(level, reference);
  const std::vector<double> grid(z_full.data(), z_full.data() + z_full.size());
  const br::HeightError h = br::height_error(level, grid, image.foreground, 128, 128);
  std::cout << "cap 128 px, k = 5/9 against full: D_H max " << d.max << " px ("
            << 100 * d.max_relative << "% of the diagonal), mean " << d.mean
            << ", height error max " << h.max * h.reference_range << " px\n";
  EXPECT_GT(d.max, 0);
  EXPECT_LT(d.max_relative, 0.01);
}
