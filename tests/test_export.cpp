// Solids, writers, heightmaps and units.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <set>

#include "basrelief/export.h"
#include "basrelief/geometry.h"
#include "basrelief/io.h"
#include "basrelief/reconstruct.h"
#include "basrelief/render.h"
#include "basrelief/sampling.h"
#include "test_helpers.h"

namespace br = basrelief;
using br::testing::TempDir;

namespace {

br::ReliefMesh cap_relief(int size, bool cutout) {
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), size, size);
  br::GridMeshOptions options;
  options.cutout = cutout;
  const br::PlanarMesh mesh = br::full_grid_mesh(image, options);
  return br::lift(mesh, br::reconstruct_heights(mesh, br::ReliefParams{}));
}

// Volume of the prisms under the top surface down to z = bottom: what a correct solid encloses.
double prism_volume(const br::ReliefMesh& top, double bottom) {
  double v = 0;
  for (Eigen::Index f = 0; f < top.triangles.rows(); ++f) {
    const Eigen::Vector3d a = top.vertices.row(top.triangles(f, 0));
    const Eigen::Vector3d b = top.vertices.row(top.triangles(f, 1));
    const Eigen::Vector3d c = top.vertices.row(top.triangles(f, 2));
    const double area = 0.5 * ((b - a).x() * (c - a).y() - (b - a).y() * (c - a).x());
    v += area * ((a.z() + b.z() + c.z()) / 3 - bottom);
  }
  return v;
}

// The triangles of `read` as index triples of `original` (each read vertex matched to the nearest
// original one, which must be within float precision), rotated so the smallest index is first.
std::multiset<std::array<int, 3>> matched_triangles(const br::ReliefMesh& read,
                                                    const br::ReliefMesh& original) {
  std::vector<int> match(static_cast<std::size_t>(read.vertices.rows()));
  for (Eigen::Index v = 0; v < read.vertices.rows(); ++v) {
    Eigen::Index best = 0;
    const double d = (original.vertices.rowwise() - read.vertices.row(v))
                         .rowwise()
                         .squaredNorm()
                         .minCoeff(&best);
    EXPECT_LT(std::sqrt(d), 1e-5 * (1 + read.vertices.row(v).norm()));
    match[static_cast<std::size_t>(v)] = static_cast<int>(best);
  }
  std::multiset<std::array<int, 3>> out;
  for (Eigen::Index f = 0; f < read.triangles.rows(); ++f) {
    std::array<int, 3> t;
    for (int k = 0; k < 3; ++k) t[k] = match[static_cast<std::size_t>(read.triangles(f, k))];
    std::rotate(t.begin(), std::min_element(t.begin(), t.end()), t.end());
    out.insert(t);
  }
  return out;
}

std::multiset<std::array<int, 3>> own_triangles(const br::ReliefMesh& m) {
  std::multiset<std::array<int, 3>> out;
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f) {
    std::array<int, 3> t = {m.triangles(f, 0), m.triangles(f, 1), m.triangles(f, 2)};
    std::rotate(t.begin(), std::min_element(t.begin(), t.end()), t.end());
    out.insert(t);
  }
  return out;
}

}  // namespace

TEST(Export, PlaqueSolidIsClosedManifoldWithTheRightVolume) {
  br::ReliefMesh top = cap_relief(64, false);
  br::apply_output_scale(top, {.height = 4.0, .width_mm = 80.0});
  const double base = 2.0;
  const br::ReliefMesh solid = br::make_solid(top, base);
  const br::EdgeCensus census = br::count_edge_uses(solid.triangles);
  EXPECT_TRUE(census.closed_manifold()) << census.boundary << " boundary, " << census.non_manifold
                                        << " non-manifold, " << census.inconsistent << " flipped";
  const double bottom = top.vertices.col(2).minCoeff() - base;
  EXPECT_NEAR(br::signed_volume(solid), prism_volume(top, bottom),
              1e-9 * prism_volume(top, bottom));
  EXPECT_DOUBLE_EQ(solid.vertices.col(2).minCoeff(), bottom);
  // The bottom adds only the outline's vertices: a plaque's outline is its border.
  EXPECT_EQ(solid.vertices.rows() - top.vertices.rows(), 4 * 63);
}

TEST(Export, CutoutSolidIsClosedManifold) {
  const br::ReliefMesh top = cap_relief(64, true);
  const br::ReliefMesh solid = br::make_solid(top, 1.0);
  const br::EdgeCensus census = br::count_edge_uses(solid.triangles);
  EXPECT_TRUE(census.closed_manifold()) << census.boundary << " boundary, " << census.non_manifold
                                        << " non-manifold, " << census.inconsistent << " flipped";
  EXPECT_GT(br::signed_volume(solid), 0);
  EXPECT_NEAR(br::signed_volume(solid), prism_volume(top, top.vertices.col(2).minCoeff() - 1.0),
              1e-6);
}

TEST(Export, CutoutTouchingItselfAtACornerStillMakesAManifoldSolid) {
  // Two squares of two triangles each, meeting only at vertex 2 (a pinch).
  br::ReliefMesh top;
  top.vertices.resize(7, 3);
  top.vertices << 0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1, 2, 1, 2, 2, 2, 2, 1, 2, 2;
  top.triangles.resize(4, 3);
  top.triangles << 0, 1, 2, 0, 2, 3, 2, 4, 5, 2, 5, 6;
  const br::ReliefMesh solid = br::make_solid(top, 0.5);
  const br::EdgeCensus census = br::count_edge_uses(solid.triangles);
  EXPECT_TRUE(census.closed_manifold()) << census.boundary << " boundary, " << census.non_manifold
                                        << " non-manifold, " << census.inconsistent << " flipped";
  EXPECT_NEAR(br::signed_volume(solid), prism_volume(top, 0.5), 1e-12);
}

TEST(Export, MeshFormatsReadBackToTheSameVerticesAndFacets) {
  TempDir dir;
  const br::ReliefMesh relief = br::make_solid(cap_relief(24, false), 1.5);
  for (const char* name : {"m.stl", "m.ply", "m.obj"}) {
    const std::string path = dir.file(name);
    const std::size_t bytes = br::write_mesh(path, relief);
    EXPECT_EQ(bytes, std::filesystem::file_size(path)) << name;
    const br::ReliefMesh back = br::read_mesh(path);
    EXPECT_EQ(back.vertices.rows(), relief.vertices.rows()) << name;
    EXPECT_EQ(back.triangles.rows(), relief.triangles.rows()) << name;
    EXPECT_TRUE(matched_triangles(back, relief) == own_triangles(relief)) << name;
  }
  // OBJ is text with shortest round-trip numbers: parsed back, every coordinate is the same double.
  std::ifstream obj(dir.file("m.obj"));
  std::string tag;
  Eigen::Index v = 0;
  double x, y, z;
  while (obj >> tag) {
    if (tag == "v" && obj >> x >> y >> z) {
      ASSERT_LT(v, relief.vertices.rows());
      EXPECT_EQ(x, relief.vertices(v, 0));
      EXPECT_EQ(y, relief.vertices(v, 1));
      EXPECT_EQ(z, relief.vertices(v, 2));
      ++v;
    } else {
      std::getline(obj, tag);
    }
  }
  EXPECT_EQ(v, relief.vertices.rows());
  EXPECT_EQ(std::filesystem::file_size(dir.file("m.stl")),
            84u + 50u * static_cast<std::size_t>(relief.triangles.rows()));
}

TEST(Export, HeightmapPixelsMatchMeshHeights) {
  TempDir dir;
  const int size = 48;
  const br::ReliefMesh relief = cap_relief(size, false);
  const double top = br::write_heightmap(dir.file("h.png"), relief, size, size);
  EXPECT_DOUBLE_EQ(top, relief.vertices.col(2).maxCoeff());
  const cv::Mat image = cv::imread(dir.file("h.png"), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(image.type(), CV_16UC1);
  ASSERT_EQ(image.cols, size);
  for (int r = 0; r < size; ++r)
    for (int c = 0; c < size; ++c) {
      // Plaque grid: vertex index = pixel index.
      const double z = relief.vertices(r * size + c, 2);
      EXPECT_NEAR(image.at<std::uint16_t>(r, c) / 65535.0 * top, std::max(z, 0.0),
                  0.51 * top / 65535.0);
    }
}

TEST(Export, OutputScaleSetsWidthAndHeight) {
  br::ReliefMesh relief = cap_relief(32, false);
  br::ReliefMesh only_height = relief;
  br::apply_output_scale(only_height, {.height = 3.0});
  EXPECT_NEAR(only_height.vertices.col(2).maxCoeff(), 3.0, 1e-12);
  EXPECT_EQ(only_height.vertices.col(0), relief.vertices.col(0));
  const double factor = br::apply_output_scale(relief, {.height = 5.0, .width_mm = 100.0});
  EXPECT_NEAR(relief.vertices.col(0).maxCoeff() - relief.vertices.col(0).minCoeff(), 100.0, 1e-9);
  EXPECT_NEAR(relief.vertices.col(2).maxCoeff(), 5.0, 1e-12);
  EXPECT_NEAR(factor, 100.0 / 31.0, 1e-12);
  br::ReliefMesh flat = relief;
  flat.vertices.col(2).setZero();
  EXPECT_THROW(br::apply_output_scale(flat, {.height = 1.0}), br::InvalidInputError);
}

TEST(Export, WritersFailCleanly) {
  TempDir dir;
  const br::ReliefMesh relief = cap_relief(16, false);
  EXPECT_THROW(br::write_mesh(dir.file("missing/out.stl"), relief), br::IOError);
  EXPECT_THROW(br::write_mesh(dir.file("out.xyz"), relief), br::InvalidInputError);
  EXPECT_THROW(br::write_heightmap(dir.file("h.jpg"), relief, 16, 16), br::InvalidInputError);
  EXPECT_THROW(br::make_solid(relief, 0.0), br::InvalidInputError);
  EXPECT_EQ(dir.entries(), 0u);
}
