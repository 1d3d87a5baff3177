// The full pixel grid as a planar mesh.
#include <gtest/gtest.h>
#include <omp.h>

#include <map>
#include <set>
#include <utility>

#include "basrelief/features.h"
#include "basrelief/geometry.h"
#include "basrelief/pipeline.h"
#include "basrelief/render.h"
#include "basrelief/sampling.h"

namespace br = basrelief;

namespace {
double signed_area(const br::PlanarMesh& m, Eigen::Index f) {
  const Eigen::Vector2d a = m.vertices.row(m.triangles(f, 0)),
                        b = m.vertices.row(m.triangles(f, 1)),
                        c = m.vertices.row(m.triangles(f, 2));
  return 0.5 * ((b - a).x() * (c - a).y() - (b - a).y() * (c - a).x());
}
}  // namespace

TEST(Sampling, PlaqueHasAVertexPerPixelAndTwoTrianglesPerQuad) {
  const br::NormalImage image = br::render_analytic_normals(br::spherical_cap(), 30, 20);
  for (br::GridDiagonal d : {br::GridDiagonal::Rising, br::GridDiagonal::Falling}) {
    br::GridMeshOptions options;
    options.diagonal = d;
    const br::PlanarMesh mesh = br::full_grid_mesh(image, options);
    EXPECT_EQ(mesh.vertices.rows(), 30 * 20);
    EXPECT_EQ(mesh.triangles.rows(), 2 * 29 * 19);
    double area = 0;
    for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
      ASSERT_NEAR(signed_area(mesh, f), 0.5, 1e-12);  // counter-clockwise, half a pixel
      area += signed_area(mesh, f);
    }
    EXPECT_NEAR(area, 29.0 * 19.0, 1e-9);
    EXPECT_TRUE(br::count_edge_uses(mesh.triangles).inconsistent == 0);
  }
}

TEST(Sampling, VerticesSitAtPixelCentresWithYUp) {
  const br::NormalImage image = br::render_analytic_normals(br::spherical_cap(), 8, 6);
  const br::PlanarMesh mesh = br::full_grid_mesh(image);
  // Pixel (col 2, row 1) -> x = 2.5, y = 6 - 1 - 0.5.
  const std::size_t i = image.index(2, 1);
  EXPECT_DOUBLE_EQ(mesh.vertices(static_cast<Eigen::Index>(i), 0), 2.5);
  EXPECT_DOUBLE_EQ(mesh.vertices(static_cast<Eigen::Index>(i), 1), 4.5);
  for (std::size_t p = 0; p < image.pixel_count(); ++p)
    EXPECT_EQ(mesh.fixed[p], image.foreground[p] ? 0 : 1);
}

TEST(Sampling, DiagonalChoiceSplitsQuadsAsNamed) {
  const br::NormalImage image = br::render_analytic_normals(br::spherical_cap(), 2, 2);
  br::NormalImage all = image;
  std::fill(all.foreground.begin(), all.foreground.end(), 1);
  for (br::GridDiagonal d : {br::GridDiagonal::Rising, br::GridDiagonal::Falling}) {
    br::GridMeshOptions options;
    options.diagonal = d;
    const br::PlanarMesh mesh = br::full_grid_mesh(all, options);
    ASSERT_EQ(mesh.triangles.rows(), 2);
    // The shared edge of the two triangles is the diagonal.
    std::vector<int> shared;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b)
        if (mesh.triangles(0, a) == mesh.triangles(1, b)) shared.push_back(mesh.triangles(0, a));
    ASSERT_EQ(shared.size(), 2u);
    const Eigen::Vector2d dir = mesh.vertices.row(shared[0]) - mesh.vertices.row(shared[1]);
    EXPECT_EQ(d == br::GridDiagonal::Rising, dir.x() * dir.y() > 0);
  }
}

TEST(Sampling, CutoutKeepsTheObjectAndAOnePixelRim) {
  const br::NormalImage image = br::render_analytic_normals(br::spherical_cap(), 40, 40);
  br::GridMeshOptions options;
  options.cutout = true;
  const br::PlanarMesh mesh = br::full_grid_mesh(image, options);
  const std::size_t foreground =
      static_cast<std::size_t>(std::count(image.foreground.begin(), image.foreground.end(), 1));
  const std::size_t fixed =
      static_cast<std::size_t>(std::count(mesh.fixed.begin(), mesh.fixed.end(), 1));
  EXPECT_EQ(static_cast<std::size_t>(mesh.vertices.rows()) - fixed, foreground);
  EXPECT_GT(fixed, 0u);
  EXPECT_LT(mesh.vertices.rows(), 40 * 40);
  // Every triangle touches the object; every fixed vertex is next to it (within one pixel).
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    bool touches = false;
    for (int k = 0; k < 3; ++k)
      touches |= !mesh.fixed[static_cast<std::size_t>(mesh.triangles(f, k))];
    ASSERT_TRUE(touches);
  }
}

// The normals are the pixels' (as doubles) at each vertex; without them (options.normals =
// false) the mesh is otherwise the same, plaque or cut-out.
TEST(Sampling, GridMeshNormalsAreThePixelsAndCanBeLeftOut) {
  const br::NormalImage image = br::render_analytic_normals(br::spherical_cap(), 31, 23);
  for (bool cutout : {false, true}) {
    br::GridMeshOptions options;
    options.cutout = cutout;
    const br::PlanarMesh with = br::full_grid_mesh(image, options);
    options.normals = false;
    const br::PlanarMesh without = br::full_grid_mesh(image, options);
    EXPECT_EQ(without.normals.rows(), 0);
    ASSERT_EQ(with.normals.rows(), with.vertices.rows());
    EXPECT_EQ(with.vertices, without.vertices);
    EXPECT_EQ(with.triangles, without.triangles);
    EXPECT_EQ(with.fixed, without.fixed);
    for (Eigen::Index v = 0; v < with.vertices.rows(); ++v) {
      const int c = static_cast<int>(with.vertices(v, 0)),
                r = 23 - 1 - static_cast<int>(with.vertices(v, 1));
      ASSERT_EQ(with.normals.row(v), image.normals[image.index(c, r)].cast<double>().transpose());
    }
  }
}

TEST(Sampling, ImagesWithoutObjectAreRejected) {
  br::NormalImage image = br::render_analytic_normals(br::spherical_cap(), 8, 8);
  std::fill(image.foreground.begin(), image.foreground.end(), 0);
  EXPECT_THROW(br::full_grid_mesh(image), br::InvalidInputError);
}

// ---- the adaptive mesh (paper Sec. 3) ----

#include <filesystem>

#include "basrelief/features.h"
#include "basrelief/io.h"
#include "basrelief/reconstruct.h"

namespace {

struct Adaptive {
  br::PlanarMesh mesh;
  br::AdaptiveMeshReport report;
  std::vector<float> distance;
};

Adaptive adaptive(const br::NormalImage& image, double k, bool cutout = false,
                  std::uint64_t seed = 1) {
  Adaptive a;
  a.distance = br::feature_distance(br::detect_features(image));
  br::AdaptiveMeshOptions options;
  options.cutout = cutout;
  options.seed = seed;
  a.mesh = br::adaptive_mesh(image, br::density_from_distance(a.distance, k), options, &a.report);
  return a;
}

double area_of(const br::PlanarMesh& m, Eigen::Index f) {
  const Eigen::Vector2d a = m.vertices.row(m.triangles(f, 0)),
                        b = m.vertices.row(m.triangles(f, 1)),
                        c = m.vertices.row(m.triangles(f, 2));
  return 0.5 * ((b - a).x() * (c - a).y() - (b - a).y() * (c - a).x());
}

}  // namespace

TEST(AdaptiveMesh, FacetCountFallsAsKGrowsAndMatchesThePrediction) {
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 256, 256);
  long previous = 1L << 40;
  for (double k : {0.5, 5.0 / 9.0, 5.0 / 7.0, 1.0}) {
    const Adaptive a = adaptive(image, k);
    const long facets = a.mesh.triangles.rows();
    EXPECT_LT(facets, previous) << "k " << k;
    previous = facets;
    // Sites as the density predicts (seeding tops the anchors up to the prediction), and a
    // planar triangulation has about two facets per vertex.
    EXPECT_NEAR(static_cast<double>(a.report.sites), a.report.predicted_sites,
                0.02 * a.report.predicted_sites + 5);
    EXPECT_NEAR(static_cast<double>(facets), 2.0 * static_cast<double>(a.report.sites),
                0.02 * facets);
  }
}

TEST(AdaptiveMesh, EdgesAreShorterNearFeatures) {
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 256, 256);
  const Adaptive a = adaptive(image, 5.0 / 9.0);
  double near_sum = 0, far_sum = 0;
  int near = 0, far = 0;
  for (Eigen::Index f = 0; f < a.mesh.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int u = a.mesh.triangles(f, k), v = a.mesh.triangles(f, (k + 1) % 3);
      if (a.mesh.fixed[u] || a.mesh.fixed[v]) continue;  // object edges only
      const Eigen::Vector2d mid =
          0.5 * (a.mesh.vertices.row(u) + a.mesh.vertices.row(v)).transpose();
      const int c = std::clamp(static_cast<int>(mid.x()), 0, 255),
                r = std::clamp(static_cast<int>(256 - mid.y()), 0, 255);
      const float d = a.distance[image.index(c, r)];
      const double length = (a.mesh.vertices.row(u) - a.mesh.vertices.row(v)).norm();
      if (d < 2) {
        near_sum += length;
        ++near;
      } else if (d > 8) {
        far_sum += length;
        ++far;
      }
    }
  ASSERT_GT(near, 100);
  ASSERT_GT(far, 100);
  EXPECT_LT(near_sum / near, 0.8 * (far_sum / far));
}

TEST(AdaptiveMesh, PlaqueTriangulationIsValidAndCoversTheImage) {
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 200, 160);
  const Adaptive a = adaptive(image, 5.0 / 9.0);
  double area = 0;
  for (Eigen::Index f = 0; f < a.mesh.triangles.rows(); ++f) {
    const double fa = area_of(a.mesh, f);
    ASSERT_GT(fa, 0) << "facet " << f << " is not counter-clockwise";
    area += fa;
  }
  // The convex hull is the rectangle of pixel centres: no overlap (areas add up), no gap.
  EXPECT_NEAR(area, 199.0 * 159.0, 1e-6 * area);
  const br::EdgeCensus census = br::count_edge_uses(a.mesh.triangles);
  EXPECT_EQ(census.non_manifold, 0u);
  EXPECT_EQ(census.inconsistent, 0u);
  // Fixed exactly where the background is.
  for (Eigen::Index v = 0; v < a.mesh.vertices.rows(); ++v) {
    const int c = static_cast<int>(a.mesh.vertices(v, 0)),
              r = static_cast<int>(160 - a.mesh.vertices(v, 1));
    ASSERT_EQ(a.mesh.fixed[v],
              image.foreground[image.index(std::min(c, 199), std::min(r, 159))] ? 0 : 1);
  }
}

TEST(AdaptiveMesh, CutoutStaysOnTheObjectAndCoversIt) {
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 200, 200);
  const Adaptive a = adaptive(image, 5.0 / 9.0, true);
  double area = 0;
  for (Eigen::Index f = 0; f < a.mesh.triangles.rows(); ++f) {
    ASSERT_GT(area_of(a.mesh, f), 0);
    area += area_of(a.mesh, f);
    bool touches_object = false;
    for (int k = 0; k < 3; ++k) touches_object |= !a.mesh.fixed[a.mesh.triangles(f, k)];
    ASSERT_TRUE(touches_object);
  }
  // Every object pixel centre is covered.
  br::ReliefMesh flat;
  flat.vertices = Eigen::MatrixXd::Zero(a.mesh.vertices.rows(), 3);
  flat.vertices.leftCols<2>() = a.mesh.vertices;
  flat.triangles = a.mesh.triangles;
  const std::vector<double> covered = br::sample_heights_at_pixels(flat, 200, 200, -1);
  for (std::size_t i = 0; i < covered.size(); ++i)
    if (image.foreground[i]) {
      ASSERT_EQ(covered[i], 0.0) << "object pixel " << i << " not covered";
    }
  // The area is the object's, give or take a pixel per boundary edge (the rim of background
  // pixel centres around it).
  const double object =
      static_cast<double>(std::count(image.foreground.begin(), image.foreground.end(), 1));
  const double boundary = static_cast<double>(br::count_edge_uses(a.mesh.triangles).boundary);
  EXPECT_NEAR(area, object, boundary);
}

TEST(AdaptiveMesh, SameSeedSameMeshOtherSeedAnother) {
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 128, 128);
  const Adaptive a = adaptive(image, 5.0 / 9.0, false, 7), b = adaptive(image, 5.0 / 9.0, false, 7);
  const Adaptive c = adaptive(image, 5.0 / 9.0, false, 8);
  EXPECT_TRUE(a.mesh.vertices == b.mesh.vertices);
  EXPECT_TRUE(a.mesh.triangles == b.mesh.triangles);
  EXPECT_FALSE(a.mesh.vertices.rows() == c.mesh.vertices.rows() &&
               a.mesh.vertices == c.mesh.vertices);
}

// Features, distances, seeding and Lloyd run on several threads; their sums are formed in a fixed
// order, so one thread and two give the same mesh to the last bit (issue 14).
TEST(AdaptiveMesh, OneAndTwoThreadsGiveTheSameMeshBitForBit) {
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 480, 400);
  const int before = omp_get_max_threads();
  std::vector<br::PlanarMesh> meshes;
  std::vector<br::AdaptiveMeshReport> reports;
  std::vector<std::vector<float>> distances;
  for (int threads : {1, 2}) {
    omp_set_num_threads(threads);
    ASSERT_EQ(omp_get_max_threads(), threads);
    distances.push_back(br::feature_distance(br::detect_features(image)));
    reports.emplace_back();
    meshes.push_back(br::adaptive_mesh(image, br::density_from_distance(distances.back(), 5.0 / 9),
                                       {}, &reports.back()));
  }
  omp_set_num_threads(before);
  EXPECT_GT(meshes[0].vertices.rows(), 10000);
  EXPECT_TRUE(distances[0] == distances[1]);
  EXPECT_TRUE(reports[0].cvt_energy == reports[1].cvt_energy);
  EXPECT_TRUE(meshes[0].vertices == meshes[1].vertices);
  EXPECT_TRUE(meshes[0].triangles == meshes[1].triangles);
  EXPECT_TRUE(meshes[0].normals == meshes[1].normals);
}

// Issue 14: the energy after the last Lloyd step costs a labelling pass and decides nothing, so
// without it the mesh is the same to the last bit, and only the report's last energy is missing.
// The density given away (the rvalue overload, which frees it before the triangulation) gives the
// same mesh as the density lent.
TEST(AdaptiveMesh, FinalEnergyAndGivenDensityDoNotChangeTheMesh) {
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 240, 200);
  const std::vector<float> rho =
      br::density_from_distance(br::feature_distance(br::detect_features(image)), 5.0 / 9);
  br::AdaptiveMeshOptions with, without;
  without.final_cvt_energy = false;
  br::AdaptiveMeshReport a, b, c;
  const br::PlanarMesh lent = br::adaptive_mesh(image, rho, with, &a);
  std::vector<float> copy = rho;
  const br::PlanarMesh given = br::adaptive_mesh(image, std::move(copy), without, &b);
  EXPECT_TRUE(copy.empty());
  ASSERT_EQ(a.cvt_iterations, 3);  // the default: the limit stopped it, not the energy
  EXPECT_EQ(b.cvt_iterations, 3);
  ASSERT_EQ(a.cvt_energy.size(), 4u);
  ASSERT_EQ(b.cvt_energy.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(a.cvt_energy[i], b.cvt_energy[i]);
  EXPECT_TRUE(lent.vertices == given.vertices);
  EXPECT_TRUE(lent.triangles == given.triangles);
  EXPECT_TRUE(lent.normals == given.normals);
  EXPECT_TRUE(lent.fixed == given.fixed);
  // One step fewer allowed: the mesh is that of a run stopped there, the energies its first ones.
  without.cvt_iterations = 2;
  const br::PlanarMesh shorter = br::adaptive_mesh(image, rho, without, &c);
  EXPECT_EQ(c.cvt_iterations, 2);
  ASSERT_EQ(c.cvt_energy.size(), 2u);
  EXPECT_EQ(c.cvt_energy[1], a.cvt_energy[1]);
  EXPECT_FALSE(shorter.vertices.rows() == lent.vertices.rows() &&
               shorter.vertices == lent.vertices);
  // A density of the wrong size is refused by both overloads.
  EXPECT_THROW(br::adaptive_mesh(image, std::vector<float>(10, 1.0f)), br::InvalidInputError);
  const std::vector<float> wrong(10, 1.0f);
  EXPECT_THROW(br::adaptive_mesh(image, wrong), br::InvalidInputError);
}

TEST(AdaptiveMesh, LloydLowersTheCvtEnergy) {
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 128, 128);
  const Adaptive a = adaptive(image, 5.0 / 9.0);
  ASSERT_GE(a.report.cvt_energy.size(), 2u);
  EXPECT_LT(a.report.cvt_energy.back(), 0.8 * a.report.cvt_energy.front());
  for (std::size_t i = 1; i < a.report.cvt_energy.size(); ++i)
    EXPECT_LE(a.report.cvt_energy[i], a.report.cvt_energy[i - 1] * (1 + 1e-9));
}

TEST(AdaptiveMesh, GridFacetCountMatchesTheGridMesh) {
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 90, 70);
  for (bool cutout : {false, true})
    for (br::GridDiagonal d : {br::GridDiagonal::Rising, br::GridDiagonal::Falling}) {
      br::GridMeshOptions options;
      options.cutout = cutout;
      options.diagonal = d;
      const br::PlanarMesh mesh = br::full_grid_mesh(image, options);
      const br::GridFacetCount count = br::count_grid_facets(image, options);
      EXPECT_EQ(count.facets, static_cast<std::size_t>(mesh.triangles.rows()));
      std::size_t object = 0;
      for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f)
        object += !(mesh.fixed[mesh.triangles(f, 0)] && mesh.fixed[mesh.triangles(f, 1)] &&
                    mesh.fixed[mesh.triangles(f, 2)]);
      EXPECT_EQ(count.object_facets, object);
    }
}

// ---- error-driven meshing of a solved relief ----

namespace {

double max_error_over_pixels(const br::ReliefMesh& mesh, const std::vector<double>& heights, int w,
                             int h) {
  const std::vector<double> z = br::sample_heights_at_pixels(mesh, w, h, std::nan(""));
  double worst = 0;
  for (std::size_t i = 0; i < z.size(); ++i)
    worst = std::max(worst, std::isnan(z[i]) ? 1e300 : std::abs(z[i] - heights[i]));
  return worst;
}

}  // namespace

TEST(ErrorMesh, AchievedMaxErrorIsAtMostTheRequestedOne) {
  const int size = 128;
  const std::vector<double> heights = br::analytic_heights(br::medallion_scene(), size, size);
  for (double bound : {2.0, 0.5, 0.1}) {
    br::ErrorMeshOptions options;
    options.max_error = bound;
    br::ErrorMeshReport report;
    const br::ReliefMesh mesh = br::error_driven_mesh(heights, size, size, options, &report);
    const double achieved = max_error_over_pixels(mesh, heights, size, size);
    EXPECT_LE(achieved, bound + 1e-9) << bound;
    EXPECT_NEAR(achieved, report.max_error, 1e-9) << bound;
    EXPECT_TRUE(br::count_edge_uses(mesh.triangles).inconsistent == 0);
  }
}

TEST(ErrorMesh, ABoundBelowRoundingEndsWithEveryPixelAVertexOnce) {
  // Regression: with max_error 1e-300 the rounding error (1e-15) at pixels already inserted
  // made them the worst again and again: a 64 x 64 relief never finished and took 1.6 GB.
  // Heights no plane fits (a hash of the pixel) need every pixel, each once.
  const int size = 32;
  std::vector<double> noise(size * size);
  for (std::size_t i = 0; i < noise.size(); ++i)
    noise[i] = std::abs(std::fmod(std::sin(static_cast<double>(i) * 12.9898) * 43758.5453, 1.0));
  br::ErrorMeshOptions options;
  options.max_error = 1e-300;
  br::ErrorMeshReport report;
  const br::ReliefMesh mesh = br::error_driven_mesh(noise, size, size, options, &report);
  EXPECT_EQ(mesh.vertices.rows(), size * size);
  EXPECT_EQ(report.insertions, static_cast<std::size_t>(size * size - 4));
  EXPECT_EQ(report.max_error, 0.0);
  // A relief with flat ground stops once what is left is exact.
  const std::vector<double> heights = br::analytic_heights(br::medallion_scene(), size, size);
  const br::ReliefMesh relief = br::error_driven_mesh(heights, size, size, options, &report);
  EXPECT_LT(relief.vertices.rows(), size * size);
  EXPECT_LE(max_error_over_pixels(relief, heights, size, size), 1e-12);
}

TEST(ErrorMesh, TriangleBudgetIsMetWithinOnePercent) {
  const int size = 128;
  const std::vector<double> heights = br::analytic_heights(br::medallion_scene(), size, size);
  for (std::size_t budget : {500u, 3000u, 10000u}) {
    br::ErrorMeshOptions options;
    options.max_triangles = budget;
    const br::ReliefMesh mesh = br::error_driven_mesh(heights, size, size, options);
    EXPECT_NEAR(static_cast<double>(mesh.triangles.rows()), static_cast<double>(budget),
                0.01 * budget);
  }
}

TEST(ErrorMesh, PlanesTakeTwoTriangles) {
  const int w = 60, h = 40;
  std::vector<double> plane(w * h), zero(w * h, 0.0);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      plane[static_cast<std::size_t>(r) * w + c] = 0.3 * (c + 0.5) - 0.2 * (h - r - 0.5) + 4;
  br::ErrorMeshOptions options;
  options.max_error = 1e-6;
  EXPECT_EQ(br::error_driven_mesh(plane, w, h, options).triangles.rows(), 2);
  EXPECT_EQ(br::error_driven_mesh(zero, w, h, options).triangles.rows(), 2);
}

// Regression: with a triangle budget and only rounding residues left (a plane; the flat ground
// of the 96 px medallion plaque at a budget of 10000, found by the paper report), a vertex's own
// pixel was chosen again and again and the same point inserted forever (gigabytes, no end).
// Before the fix these calls did not return.
TEST(ErrorMesh, ATriangleBudgetOnAPlaneEndsWithDistinctVertices) {
  const int w = 32, h = 32;
  std::vector<double> plane(w * h);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      plane[static_cast<std::size_t>(r) * w + c] = 0.1 * (c + 0.5) + 0.3 * (h - r - 0.5);
  for (const std::size_t budget : {100, 1000, 1900}) {
    br::ErrorMeshOptions options;
    options.max_triangles = budget;
    const br::ReliefMesh mesh = br::error_driven_mesh(plane, w, h, options);
    std::set<std::pair<double, double>> points;
    for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v)
      points.emplace(mesh.vertices(v, 0), mesh.vertices(v, 1));
    EXPECT_EQ(points.size(), static_cast<std::size_t>(mesh.vertices.rows())) << budget;
    EXPECT_LE(mesh.vertices.rows(), w * h);
    EXPECT_LE(mesh.triangles.rows(), static_cast<Eigen::Index>(budget) + 1);
  }
  br::ReliefOptions options;
  options.mesh = br::MeshMode::Error;
  options.triangles = 10000;
  const br::ReliefResult result =
      br::make_relief(br::render_analytic_normals(br::medallion_scene(), 96, 96), options);
  const br::ReliefLevel& level = result.levels.front();
  EXPECT_LE(level.stats.vertices, 96u * 96u);
  EXPECT_LE(level.stats.facets, 10001u);
  // Fewer triangles than the budget only once every pixel is on the mesh exactly.
  if (level.stats.facets < 10000) {
    EXPECT_EQ(level.error_mesh.max_error_px, 0.0);
  }
}

TEST(ErrorMesh, BackgroundVerticesAreExactlyZeroAndOutputIsDeterministic) {
  const int size = 96;
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), size, size);
  const br::PlanarMesh full = br::full_grid_mesh(image);
  const Eigen::VectorXd z = br::reconstruct_heights(full, br::ReliefParams{});
  const std::vector<double> heights(z.data(), z.data() + z.size());
  br::ErrorMeshOptions options;
  options.max_error = 0.05;
  const br::ReliefMesh a = br::error_driven_mesh(heights, size, size, options);
  const br::ReliefMesh b = br::error_driven_mesh(heights, size, size, options);
  EXPECT_TRUE(a.vertices == b.vertices && a.triangles == b.triangles);
  int background = 0;
  for (Eigen::Index v = 0; v < a.vertices.rows(); ++v) {
    const int c = static_cast<int>(a.vertices(v, 0)), r = static_cast<int>(size - a.vertices(v, 1));
    if (!image.foreground[image.index(c, r)]) {
      ASSERT_EQ(a.vertices(v, 2), 0.0);
      ++background;
    }
  }
  EXPECT_GT(background, 4);
  // The flat ground costs almost nothing: triangles with only background corners are few
  // against its pixels.
  std::size_t ground_triangles = 0, ground_pixels = 0;
  for (Eigen::Index f = 0; f < a.triangles.rows(); ++f) {
    bool ground = true;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Index v = a.triangles(f, k);
      const int c = static_cast<int>(a.vertices(v, 0)),
                r = static_cast<int>(size - a.vertices(v, 1));
      ground = ground && !image.foreground[image.index(c, r)];
    }
    ground_triangles += ground;
  }
  for (auto f : image.foreground) ground_pixels += !f;
  EXPECT_LT(ground_triangles, ground_pixels / 10);
}

TEST(ErrorMesh, ErrorFallsAsTheMeshGrows) {
  const int size = 128;
  const std::vector<double> heights = br::analytic_heights(br::medallion_scene(), size, size);
  // The smallest mesh for a bound: tighter bounds take strictly more triangles (one greedy
  // sequence, stopped earlier or later).
  long previous_facets = 0;
  for (double bound : {4.0, 2.0, 1.0, 0.5, 0.25, 0.1}) {
    br::ErrorMeshOptions options;
    options.max_error = bound;
    const long facets = br::error_driven_mesh(heights, size, size, options).triangles.rows();
    EXPECT_GT(facets, previous_facets) << bound;
    previous_facets = facets;
  }
  // For a budget, the RMS error falls as it grows. (The max error need not: a Delaunay insertion
  // can flip an edge across a cliff and raise it for a while.)
  double previous_rms = 1e300;
  for (std::size_t budget : {250u, 500u, 1000u, 2000u, 4000u, 8000u}) {
    br::ErrorMeshOptions options;
    options.max_triangles = budget;
    const std::vector<double> z = br::sample_heights_at_pixels(
        br::error_driven_mesh(heights, size, size, options), size, size);
    double sum = 0;
    for (std::size_t i = 0; i < z.size(); ++i) sum += (z[i] - heights[i]) * (z[i] - heights[i]);
    const double rms = std::sqrt(sum / static_cast<double>(z.size()));
    EXPECT_LT(rms, previous_rms) << budget;
    previous_rms = rms;
  }
}

namespace {

constexpr br::ErrorMeshTriangulation kRules[] = {br::ErrorMeshTriangulation::DataDependent,
                                                 br::ErrorMeshTriangulation::Delaunay};

// A height field that is a triangulation's business: the plaque covered exactly once by
// counter-clockwise triangles with consistent edges and distinct vertices at pixel centres.
void expect_valid_plaque(const br::ReliefMesh& mesh, int w, int h) {
  double area = 0;
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    const Eigen::RowVector3d a = mesh.vertices.row(mesh.triangles(f, 0)),
                             b = mesh.vertices.row(mesh.triangles(f, 1)),
                             c = mesh.vertices.row(mesh.triangles(f, 2));
    const double twice = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
    ASSERT_GT(twice, 0) << "triangle " << f;
    area += twice / 2;
  }
  EXPECT_DOUBLE_EQ(area, (w - 1.0) * (h - 1.0));
  const br::EdgeCensus census = br::count_edge_uses(mesh.triangles);
  EXPECT_EQ(census.inconsistent, 0u);
  EXPECT_EQ(census.non_manifold, 0u);
  // One boundary, on the frame: a crack (a vertex on another triangle's edge) would open an
  // inner one.
  const std::vector<std::vector<int>> loops = br::boundary_loops(mesh.triangles);
  EXPECT_EQ(loops.size(), 1u);
  for (const std::vector<int>& loop : loops)
    for (const int v : loop) {
      const double x = mesh.vertices(v, 0), y = mesh.vertices(v, 1);
      EXPECT_TRUE(x == 0.5 || y == 0.5 || x == w - 0.5 || y == h - 0.5) << x << ", " << y;
    }
  std::set<std::pair<double, double>> points;
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v) {
    const double x = mesh.vertices(v, 0), y = mesh.vertices(v, 1);
    EXPECT_EQ(x - std::floor(x), 0.5);
    EXPECT_EQ(y - std::floor(y), 0.5);
    points.emplace(x, y);
  }
  EXPECT_EQ(points.size(), static_cast<std::size_t>(mesh.vertices.rows()));
}

// A ridge along a slanted line: a tent 20 high and 10 wide on each side over the line
// y = 0.37 x + 20 (pixel centres, y up), 0 elsewhere.
std::vector<double> slanted_ridge(int w, int h) {
  std::vector<double> z(static_cast<std::size_t>(w) * h);
  const double norm = std::sqrt(1 + 0.37 * 0.37);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const double distance = std::abs((h - r - 0.5) - 0.37 * (c + 0.5) - 20) / norm;
      z[static_cast<std::size_t>(r) * w + c] = std::max(0.0, 20 - 2 * distance);
    }
  return z;
}

}  // namespace

TEST(ErrorMesh, BothTriangulationsHoldTheBoundOnAValidPlaque) {
  const int size = 128;
  const std::vector<double> heights = br::analytic_heights(br::medallion_scene(), size, size);
  for (const br::ErrorMeshTriangulation rule : kRules)
    for (double bound : {2.0, 0.5, 0.1}) {
      br::ErrorMeshOptions options;
      options.max_error = bound;
      options.triangulation = rule;
      br::ErrorMeshReport report;
      const br::ReliefMesh mesh = br::error_driven_mesh(heights, size, size, options, &report);
      const double achieved = max_error_over_pixels(mesh, heights, size, size);
      EXPECT_LE(achieved, bound + 1e-9) << bound;
      EXPECT_NEAR(achieved, report.max_error, 1e-9) << bound;
      expect_valid_plaque(mesh, size, size);
    }
}

// The Delaunay rule's mesh has empty circumcircles: no vertex strictly inside the circle of a
// triangle next to it (exact, on doubled coordinates, which are small integers).
TEST(ErrorMesh, TheDelaunayRuleGivesEmptyCircumcircles) {
  const int size = 96;
  const std::vector<double> heights = br::analytic_heights(br::medallion_scene(), size, size);
  br::ErrorMeshOptions options;
  options.max_error = 0.2;
  options.triangulation = br::ErrorMeshTriangulation::Delaunay;
  const br::ReliefMesh mesh = br::error_driven_mesh(heights, size, size, options);
  auto point = [&](int v) {
    return std::pair<long long, long long>(std::llround(2 * mesh.vertices(v, 0)),
                                           std::llround(2 * mesh.vertices(v, 1)));
  };
  std::map<std::pair<int, int>, int> opposite;  // directed edge -> the vertex across it
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      opposite[{mesh.triangles(f, k), mesh.triangles(f, (k + 1) % 3)}] =
          mesh.triangles(f, (k + 2) % 3);
  std::size_t checked = 0;
  for (const auto& [edge, c] : opposite) {
    const auto across = opposite.find({edge.second, edge.first});
    if (across == opposite.end()) continue;
    const auto [ax, ay] = point(edge.first);
    const auto [bx, by] = point(edge.second);
    const auto [cx, cy] = point(c);
    const auto [dx, dy] = point(across->second);
    const long long adx = ax - dx, ady = ay - dy, bdx = bx - dx, bdy = by - dy, cdx = cx - dx,
                    cdy = cy - dy;
    const long long det = adx * (bdy * (cdx * cdx + cdy * cdy) - (bdx * bdx + bdy * bdy) * cdy) -
                          ady * (bdx * (cdx * cdx + cdy * cdy) - (bdx * bdx + bdy * bdy) * cdx) +
                          (adx * adx + ady * ady) * (bdx * cdy - bdy * cdx);
    EXPECT_LE(det, 0) << "edge " << edge.first << "-" << edge.second;
    ++checked;
  }
  EXPECT_GT(checked, 100u);
}

// The four corners of a square are cocircular, so either diagonal is Delaunay: the one along the
// fold of min(x, y) (or of its mirror) fits exactly, the other misses by half the fold. A rule
// that breaks ties without looking at the heights fails one of the two.
TEST(ErrorMesh, CocircularTiesTakeTheDiagonalThatFitsTheHeights) {
  const int n = 9;
  for (const bool mirrored : {false, true}) {
    std::vector<double> fold(n * n);
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c)
        fold[static_cast<std::size_t>(r) * n + c] = std::min(mirrored ? n - 1 - c : c, n - 1 - r);
    for (const br::ErrorMeshTriangulation rule : kRules) {
      br::ErrorMeshOptions options;
      options.max_error = 1e-9;
      options.triangulation = rule;
      br::ErrorMeshReport report;
      const br::ReliefMesh mesh = br::error_driven_mesh(fold, n, n, options, &report);
      EXPECT_EQ(mesh.triangles.rows(), 2) << mirrored;
      EXPECT_EQ(report.insertions, 0u) << mirrored;
      EXPECT_LE(max_error_over_pixels(mesh, fold, n, n), 1e-12) << mirrored;
    }
  }
}

// Along a ridge that no pixel row or column follows, Delaunay triangles must stay short across
// it; data-dependent diagonals run along it (40 triangles against 64 when this was written).
TEST(ErrorMesh, DataDependentDiagonalsFollowASlantedRidgeWithFewerTriangles) {
  const int w = 200, h = 120;
  const std::vector<double> ridge = slanted_ridge(w, h);
  std::map<br::ErrorMeshTriangulation, long> triangles;
  for (const br::ErrorMeshTriangulation rule : kRules) {
    br::ErrorMeshOptions options;
    options.max_error = 0.5;
    options.triangulation = rule;
    const br::ReliefMesh mesh = br::error_driven_mesh(ridge, w, h, options);
    EXPECT_LE(max_error_over_pixels(mesh, ridge, w, h), 0.5);
    expect_valid_plaque(mesh, w, h);
    triangles[rule] = mesh.triangles.rows();
  }
  EXPECT_LE(static_cast<double>(triangles[br::ErrorMeshTriangulation::DataDependent]),
            0.75 * static_cast<double>(triangles[br::ErrorMeshTriangulation::Delaunay]));
}

TEST(ErrorMesh, NeedsAStopRule) {
  std::vector<double> z(16, 0.0);
  EXPECT_THROW(br::error_driven_mesh(z, 4, 4, {}), br::InvalidInputError);
  br::ErrorMeshOptions options;
  options.max_error = 1;
  EXPECT_THROW(br::error_driven_mesh(z, 5, 4, options), br::InvalidInputError);
}

// The scans search rows in single precision first. Far from zero (heights 10^4 with details of
// 10^-1, bound 10^-3: single precision rounds at 6e-4 there) that first pass is mostly noise;
// the bound must still hold exactly and the mesh stay about the one of the same details at 0.
TEST(ErrorMesh, TheBoundHoldsExactlyOnHeightsFarFromZero) {
  const int size = 96;
  const std::vector<double> details = br::analytic_heights(br::medallion_scene(), size, size);
  const double top = *std::max_element(details.begin(), details.end());
  std::vector<double> near_zero(details.size()), far(details.size());
  for (std::size_t i = 0; i < details.size(); ++i) {
    near_zero[i] = 0.1 * details[i] / top;
    far[i] = 1e4 + near_zero[i];
  }
  for (const br::ErrorMeshTriangulation rule : kRules) {
    br::ErrorMeshOptions options;
    options.max_error = 1e-3;
    options.triangulation = rule;
    br::ErrorMeshReport report;
    const br::ReliefMesh mesh = br::error_driven_mesh(far, size, size, options, &report);
    EXPECT_LE(max_error_over_pixels(mesh, far, size, size), options.max_error + 1e-11);
    EXPECT_LE(report.max_error, options.max_error);
    expect_valid_plaque(mesh, size, size);
    const br::ReliefMesh reference = br::error_driven_mesh(near_zero, size, size, options);
    EXPECT_NEAR(static_cast<double>(mesh.triangles.rows()),
                static_cast<double>(reference.triangles.rows()),
                0.1 * static_cast<double>(reference.triangles.rows()));
  }
}

// With a budget the last exact rescan looks only at triangles within the single-precision
// rounding of the worst: the stated largest error must still be the exact one over every pixel,
// also far from zero, where that rounding (6e-4 at 10^4) is about the errors themselves.
TEST(ErrorMesh, ABudgetStatesTheExactLargestError) {
  const int size = 96;
  const std::vector<double> details = br::analytic_heights(br::medallion_scene(), size, size);
  const double top = *std::max_element(details.begin(), details.end());
  for (const double offset : {0.0, 1e4})
    for (const std::size_t budget : {200u, 2000u, 8000u}) {
      std::vector<double> heights(details.size());
      for (std::size_t i = 0; i < details.size(); ++i) heights[i] = offset + 0.1 * details[i] / top;
      br::ErrorMeshOptions options;
      options.max_triangles = budget;
      br::ErrorMeshReport report;
      const br::ReliefMesh mesh = br::error_driven_mesh(heights, size, size, options, &report);
      EXPECT_NEAR(report.max_error, max_error_over_pixels(mesh, heights, size, size), 1e-11)
          << offset << " " << budget;
    }
}

// Large images with a bound are meshed in two pieces beside a seam column (one a thread). The
// pieces must join without a crack, keep the bound over every pixel (the seam's too) and cost
// about the triangles of one piece.
TEST(ErrorMesh, TwoPiecesJoinWithoutACrackWithinTheBound) {
  const int w = 640, h = 480;  // above kErrorMeshPiecesMinPixels: two pieces by default
  ASSERT_GE(static_cast<std::size_t>(w) * h, br::kErrorMeshPiecesMinPixels);
  const std::vector<double> heights = br::analytic_heights(br::medallion_scene(), w, h);
  for (const br::ErrorMeshTriangulation rule : kRules) {
    br::ErrorMeshOptions options;
    options.max_error = 0.25;
    options.triangulation = rule;
    br::ErrorMeshReport report;
    const br::ReliefMesh two = br::error_driven_mesh(heights, w, h, options, &report);
    const double achieved = max_error_over_pixels(two, heights, w, h);
    EXPECT_LE(achieved, options.max_error + 1e-9);
    EXPECT_NEAR(achieved, report.max_error, 1e-9);
    expect_valid_plaque(two, w, h);
    options.pieces = 1;
    const br::ReliefMesh one = br::error_driven_mesh(heights, w, h, options);
    EXPECT_NEAR(static_cast<double>(two.triangles.rows()),
                static_cast<double>(one.triangles.rows()),
                0.05 * static_cast<double>(one.triangles.rows()));
    options.pieces = 2;
    EXPECT_EQ(br::error_driven_mesh(heights, w, h, options).triangles, two.triangles);
  }
  // A bound and a budget at once stay in one piece; a budget too small for the seam's share too.
  br::ErrorMeshOptions both;
  both.max_triangles = 100000;
  both.max_error = 0.1;
  both.pieces = 2;
  EXPECT_THROW(br::error_driven_mesh(heights, w, h, both), br::InvalidInputError);
  both.max_error = 0;
  both.max_triangles = 20;
  EXPECT_THROW(br::error_driven_mesh(heights, w, h, both), br::InvalidInputError);
  both.pieces = 3;
  both.max_triangles = 0;
  both.max_error = 1;
  EXPECT_THROW(br::error_driven_mesh(heights, w, h, both), br::InvalidInputError);
}

// A triangle budget in two pieces (the default on large images): the greedy insertion over both
// pieces at once, always into the one whose worst error is the larger, until they have the
// budget between them. Two threads run the pieces ahead of that merge and take back what went
// past it: the mesh must be the one thread's to the bit, the count the budget's, the pieces
// joined without a crack, the stated largest error the exact one, and about as close as one
// piece's.
TEST(ErrorMesh, ABudgetInTwoPiecesIsTheSameOnOneAndTwoThreads) {
  const int w = 640, h = 480;
  const std::vector<double> heights = br::analytic_heights(br::medallion_scene(), w, h);
  const int before = omp_get_max_threads();
  for (const br::ErrorMeshTriangulation rule : kRules)
    for (const std::size_t budget : {4000u, 60000u}) {
      br::ErrorMeshOptions options;
      options.max_triangles = budget;
      options.triangulation = rule;
      br::ReliefMesh meshes[2];
      br::ErrorMeshReport report;
      for (int threads : {1, 2}) {
        omp_set_num_threads(threads);
        meshes[threads - 1] = br::error_driven_mesh(heights, w, h, options, &report);
      }
      omp_set_num_threads(before);
      EXPECT_EQ(report.pieces, 2);
      EXPECT_TRUE(meshes[0].vertices == meshes[1].vertices) << budget;
      EXPECT_TRUE(meshes[0].triangles == meshes[1].triangles) << budget;
      const auto n = static_cast<std::size_t>(meshes[1].triangles.rows());
      EXPECT_TRUE(n == budget || n == budget + 1) << n;
      expect_valid_plaque(meshes[1], w, h);
      EXPECT_NEAR(report.max_error, max_error_over_pixels(meshes[1], heights, w, h), 1e-9);
      options.pieces = 1;
      br::ErrorMeshReport one;
      br::error_driven_mesh(heights, w, h, options, &one);
      EXPECT_EQ(one.pieces, 1);
      EXPECT_LT(report.max_error, 1.25 * one.max_error) << budget;
    }
  // A budget beyond what the pixels hold (heights no plane fits): both pieces run out, and every
  // pixel is a vertex once, on one thread and on two.
  const int nw = 64, nh = 48;
  std::vector<double> noise(nw * nh);
  for (std::size_t i = 0; i < noise.size(); ++i)
    noise[i] = std::abs(std::fmod(std::sin(static_cast<double>(i) * 12.9898) * 43758.5453, 1.0));
  br::ErrorMeshOptions all;
  all.max_triangles = 100000;
  all.pieces = 2;
  br::ReliefMesh meshes[2];
  for (int threads : {1, 2}) {
    omp_set_num_threads(threads);
    br::ErrorMeshReport report;
    meshes[threads - 1] = br::error_driven_mesh(noise, nw, nh, all, &report);
    EXPECT_EQ(report.pieces, 2);
    EXPECT_EQ(report.max_error, 0.0);
  }
  omp_set_num_threads(before);
  EXPECT_EQ(meshes[1].vertices.rows(), nw * nh);
  EXPECT_TRUE(meshes[0].vertices == meshes[1].vertices);
  EXPECT_TRUE(meshes[0].triangles == meshes[1].triangles);
  expect_valid_plaque(meshes[1], nw, nh);
}

// ---- the error mesher's inner loop (src/sampling/triangle_scan.h) ----

#include <random>

#include "sampling/triangle_scan.h"

namespace {

namespace bd = br::detail;

// Counter-clockwise triangles with corners in a w x h image: slivers, horizontal and vertical
// edges, long and short, a fixed seed.
std::vector<std::array<bd::ScanInt, 6>> some_triangles(int w, int h, int count) {
  std::mt19937 random(7);
  std::vector<std::array<bd::ScanInt, 6>> out;
  while (static_cast<int>(out.size()) < count) {
    const int reach = out.size() % 3 == 0 ? 4 : out.size() % 3 == 1 ? 20 : std::max(w, h);
    std::array<bd::ScanInt, 6> t;
    t[0] = random() % w;
    t[1] = random() % h;
    for (int k = 1; k < 3; ++k) {
      t[2 * k] = std::clamp<bd::ScanInt>(
          t[0] + static_cast<int>(random() % (2 * reach + 1)) - reach, 0, w - 1);
      t[2 * k + 1] = std::clamp<bd::ScanInt>(
          t[1] + static_cast<int>(random() % (2 * reach + 1)) - reach, 0, h - 1);
    }
    if (out.size() % 5 == 0) t[3] = t[1];  // a horizontal edge
    const bd::ScanInt twice = (t[2] - t[0]) * (t[5] - t[1]) - (t[4] - t[0]) * (t[3] - t[1]);
    if (twice == 0) continue;
    if (twice < 0) {
      std::swap(t[2], t[4]);
      std::swap(t[3], t[5]);
    }
    out.push_back(t);
  }
  return out;
}

}  // namespace

// Every row's span is exactly the pixel centres with all three edge functions >= 0 (the closed
// triangle), clipped to the columns asked for.
TEST(ErrorMesh, TriangleRowsAreThePixelsOfTheClosedTriangle) {
  const int w = 70, h = 50;
  std::size_t rows_seen = 0;
  for (const auto& t : some_triangles(w, h, 3000)) {
    const bd::ScanInt x[3] = {t[0], t[2], t[4]}, y[3] = {t[1], t[3], t[5]};
    const bd::ScanInt first = t[0] % 3 == 0 ? 0 : 5, last = t[1] % 4 == 0 ? w - 1 : 60;
    std::map<bd::ScanInt, std::pair<bd::ScanInt, bd::ScanInt>> expected;
    for (bd::ScanInt py = 0; py < h; ++py)
      for (bd::ScanInt px = first; px <= last; ++px) {
        bool inside = true;
        for (int k = 0; k < 3; ++k) {
          const int n = (k + 1) % 3;
          inside = inside && (x[n] - x[k]) * (py - y[k]) - (y[n] - y[k]) * (px - x[k]) >= 0;
        }
        if (!inside) continue;
        auto [it, added] = expected.try_emplace(py, px, px);
        if (!added) it->second.second = px;
      }
    std::map<bd::ScanInt, std::pair<bd::ScanInt, bd::ScanInt>> got;
    bd::ScanInt previous = -1;
    bd::TriangleRows(x, y, first, last)
        .for_each([&](bd::ScanInt row, bd::ScanInt lo, bd::ScanInt hi) {
          EXPECT_GT(row, previous);  // bottom to top, each row once
          previous = row;
          got[row] = {lo, hi};
          return true;
        });
    ASSERT_EQ(got, expected) << t[0] << "," << t[1] << " " << t[2] << "," << t[3] << " " << t[4]
                             << "," << t[5];
    rows_seen += got.size();
  }
  EXPECT_GT(rows_seen, 20000u);
}

// The lanes give the scalar loop's maximum to the bit, for every span length and for spans at
// either end of the array (where the masked lanes lie on the span's other side).
template <typename T, int W>
void expect_lanes_match_one_at_a_time() {
  std::mt19937 random(11);
  std::uniform_real_distribution<T> height(-50, 50);
  std::vector<T> values(64);
  for (T& v : values) v = height(random);
  const T z = static_cast<T>(3.25), g = static_cast<T>(-0.7);
  for (std::size_t start = 0; start < values.size(); ++start)
    for (int n = 1; start + static_cast<std::size_t>(n) <= values.size(); ++n) {
      const T one = bd::span_max_error<T, 1>(values.data(), start, n, z, g);
      const T lanes = bd::span_max_error<T, W>(values.data(), start, n, z, g);
      ASSERT_EQ(std::memcmp(&one, &lanes, sizeof one), 0) << start << " " << n;
      T reference = 0;
      for (int i = 0; i < n; ++i)
        reference = std::max(reference, std::abs(z + g * static_cast<T>(i) - values[start + i]));
      ASSERT_EQ(one, reference);
    }
}

TEST(ErrorMesh, SpanLanesGiveTheScalarMaximumToTheBit) {
  expect_lanes_match_one_at_a_time<float, 4>();
  expect_lanes_match_one_at_a_time<float, 8>();
  expect_lanes_match_one_at_a_time<double, 2>();
  expect_lanes_match_one_at_a_time<double, 4>();
}

// The first pass of a scan finds the same row, error and stop in every lanes the processor has.
TEST(ErrorMesh, WorstRowIsTheSameInEveryLanes) {
  const int w = 90, h = 40;
  std::mt19937 random(5);
  std::uniform_real_distribution<double> height(0, 10);
  std::vector<double> heights(static_cast<std::size_t>(w) * h);
  for (double& v : heights) v = height(random);
  const std::vector<float> coarse(heights.begin(), heights.end());
  const std::vector<double> widened(coarse.begin(), coarse.end());
  std::vector<bd::ScanLanes> lanes = {bd::ScanLanes::One, bd::ScanLanes::Narrow};
  if (bd::widest_scan_lanes(heights.size()) == bd::ScanLanes::Wide)
    lanes.push_back(bd::ScanLanes::Wide);
  EXPECT_EQ(bd::widest_scan_lanes(15), bd::ScanLanes::One);
  std::size_t stopped = 0;
  for (const auto& t : some_triangles(w, h, 2000)) {
    const bd::ScanInt x[3] = {t[0], t[2], t[4]}, y[3] = {t[1], t[3], t[5]};
    const bd::TriangleRows rows(x, y, 0, w - 1);
    bd::ScanPlane plane;
    plane.z0 = 5;
    plane.gx = 0.01 * static_cast<double>(t[2] - 40);
    plane.gy = -0.02 * static_cast<double>(t[3] - 20);
    plane.x0 = x[0];
    plane.y0 = y[0];
    const double limit = t[4] % 2 == 0 ? HUGE_VAL : 6.0;
    const bd::WorstRow a =
        bd::worst_row_in(bd::ScanLanes::One, coarse.data(), w, h, rows, plane, limit);
    const bd::WorstRow e =
        bd::worst_row_in(bd::ScanLanes::One, heights.data(), w, h, rows, plane, limit);
    stopped += !a.complete;
    for (const bd::ScanLanes l : lanes) {
      const bd::WorstRow b = bd::worst_row_in(l, coarse.data(), w, h, rows, plane, limit);
      EXPECT_TRUE(a.error == b.error && a.start == b.start && a.count == b.count && a.z == b.z &&
                  a.complete == b.complete);
      const bd::WorstRow f = bd::worst_row_in(l, heights.data(), w, h, rows, plane, limit);
      EXPECT_TRUE(e.error == f.error && e.start == f.start && e.count == f.count && e.z == f.z &&
                  e.complete == f.complete);
      // In double on the floats themselves: as on the double array of the same values.
      const bd::WorstRow c =
          bd::worst_row_in(bd::ScanLanes::One, widened.data(), w, h, rows, plane, limit);
      const bd::WorstRow d = bd::worst_row_in_double(l, coarse.data(), w, h, rows, plane, limit);
      EXPECT_TRUE(c.error == d.error && c.start == d.start && c.count == d.count && c.z == d.z &&
                  c.complete == d.complete);
    }
  }
  EXPECT_GT(stopped, 50u);
}

// Images too small for the lanes (fewer pixels than two vectors) and slivers one pixel wide,
// with heights in double and in single precision (which the mesher then reads from its float
// copy): the bound holds at every pixel, exactly as reported.
TEST(ErrorMesh, TinyAndThinImagesHoldTheBound) {
  for (const auto& [w, h] : {std::pair{2, 2}, {3, 3}, {2, 7}, {7, 2}, {4, 4}, {3, 17}, {40, 2}}) {
    std::vector<double> noise(static_cast<std::size_t>(w) * h);
    for (std::size_t i = 0; i < noise.size(); ++i)
      noise[i] = std::abs(std::fmod(std::sin(static_cast<double>(i) * 12.9898) * 43758.5453, 1.0));
    if (w * h % 2 == 0)
      for (double& v : noise) v = static_cast<float>(v);
    for (const double bound : {0.3, 0.05}) {
      br::ErrorMeshOptions options;
      options.max_error = bound;
      br::ErrorMeshReport report;
      const br::ReliefMesh mesh = br::error_driven_mesh(noise, w, h, options, &report);
      const double achieved = max_error_over_pixels(mesh, noise, w, h);
      EXPECT_LE(achieved, bound) << w << " x " << h;
      EXPECT_NEAR(achieved, report.max_error, 1e-12) << w << " x " << h;
    }
  }
}

#include "sampling/cvt.h"

// One Lloyd step against a brute-force one: every pixel's nearest site by scanning all sites
// (ties to the lower index), the energy and each site's weighted sums in scan order. The bucket
// search and the two threads' sums must give these exact bits (the sums were serial before).
TEST(AdaptiveMesh, LloydStepEqualsABruteForceStepBitForBit) {
  const int w = 61, h = 47;
  std::mt19937_64 random(5);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<float> rho(static_cast<std::size_t>(w) * h);
  std::vector<std::uint8_t> region(rho.size()), active(rho.size(), 1);
  for (std::size_t i = 0; i < rho.size(); ++i) {
    rho[i] = static_cast<float>(0.05 + unit(random));
    region[i] = (i % w) < 20 ? 0 : 1;
    active[i] = i % 13 != 0;
  }
  br::detail::CvtSites sites;
  for (int s = 0; s < 300; ++s) {
    const double x = 0.5 + unit(random) * (w - 1), y = 0.5 + unit(random) * (h - 1);
    sites.position.emplace_back(x, y);
    const int c = std::min(w - 1, static_cast<int>(x)),
              r = std::min(h - 1, static_cast<int>(h - y));
    sites.region.push_back(region[static_cast<std::size_t>(r) * w + c]);
    sites.movable.push_back(s % 7 != 0);
  }
  sites.position.push_back(sites.position[10]);  // a tie: the lower index wins
  sites.region.push_back(sites.region[10]);
  sites.movable.push_back(1);
  const std::size_t n = sites.position.size();
  std::vector<double> mass(n, 0), sx(n, 0), sy(n, 0);
  double energy = 0;
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const std::size_t i = static_cast<std::size_t>(r) * w + c;
      if (!active[i]) continue;
      const float px = static_cast<float>(c + 0.5), py = static_cast<float>(h - r - 0.5);
      int best = -1;
      float best_d2 = 0;
      for (std::size_t s = 0; s < n; ++s) {
        const float dx = static_cast<float>(sites.position[s].x()) - px;
        const float dy = static_cast<float>(sites.position[s].y()) - py;
        const float d2 = dx * dx + dy * dy;
        if (best < 0 || d2 < best_d2) {
          best = static_cast<int>(s);
          best_d2 = d2;
        }
      }
      energy += rho[i] * static_cast<double>(best_d2);
      if (sites.movable[best] && sites.region[best] == region[i]) {
        mass[best] += rho[i];
        sx[best] += rho[i] * (c + 0.5);
        sy[best] += rho[i] * (h - r - 0.5);
      }
    }
  std::vector<Eigen::Vector2d> expected = sites.position;
  for (std::size_t s = 0; s < n; ++s) {
    if (!sites.movable[s] || mass[s] <= 0) continue;
    const Eigen::Vector2d centroid(sx[s] / mass[s], sy[s] / mass[s]);
    const int c = std::clamp(static_cast<int>(centroid.x()), 0, w - 1);
    const int r = std::clamp(static_cast<int>(h - centroid.y()), 0, h - 1);
    const std::size_t i = static_cast<std::size_t>(r) * w + c;
    if (active[i] && region[i] == sites.region[s]) expected[s] = centroid;
  }
  const int before = omp_get_max_threads();
  for (int threads : {1, 2}) {
    omp_set_num_threads(threads);
    br::detail::CvtSites moved = sites;
    const br::detail::CvtDomain domain{w, h, rho.data(), region.data(), active.data()};
    const br::detail::LloydResult result =
        br::detail::lloyd_relaxation(domain, moved, 1, 0.0, {}, false);
    ASSERT_EQ(result.iterations, 1);
    ASSERT_EQ(result.energies.size(), 1u);
    EXPECT_EQ(result.energies[0], energy) << threads << " threads";
    EXPECT_TRUE(moved.position == expected) << threads << " threads";
  }
  omp_set_num_threads(before);
}
