// Heat maps of an error: the colour bar's range against the measured maximum, the colours at its
// ends, the pictures, and the coloured PLY read back.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "basrelief/heatmap.h"
#include "basrelief/io.h"
#include "basrelief/metrics.h"
#include "test_helpers.h"

namespace br = basrelief;

namespace {

br::ReliefMesh bump_grid(int n) {
  br::ReliefMesh m;
  m.vertices.resize((n + 1) * (n + 1), 3);
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i)
      m.vertices.row(j * (n + 1) + i) << i, j,
          2 * std::exp(-((i - n / 2.0) * (i - n / 2.0) + (j - n / 2.0) * (j - n / 2.0)) / 6);
  m.triangles.resize(2 * n * n, 3);
  int f = 0;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = j * (n + 1) + i;
      m.triangles.row(f++) << a, a + 1, a + n + 2;
      m.triangles.row(f++) << a, a + n + 2, a + n + 1;
    }
  return m;
}

// The vertex colours of a binary PLY written by write_colored_ply: x, y, z floats then r, g, b.
std::vector<std::array<std::uint8_t, 3>> read_ply_colours(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string line, header;
  std::size_t vertices = 0;
  while (std::getline(in, line) && line != "end_header") {
    header += line + "\n";
    if (line.rfind("element vertex ", 0) == 0) vertices = std::stoul(line.substr(15));
  }
  EXPECT_NE(header.find("property uchar red\nproperty uchar green\nproperty uchar blue\n"),
            std::string::npos);
  std::vector<std::array<std::uint8_t, 3>> colours(vertices);
  for (auto& c : colours) {
    char xyz[12];
    in.read(xyz, 12);
    in.read(reinterpret_cast<char*>(c.data()), 3);
  }
  EXPECT_TRUE(in.good());
  return colours;
}

std::size_t count_colour(const cv::Mat& bgr, const std::array<std::uint8_t, 3>& rgb) {
  std::size_t n = 0;
  for (int r = 0; r < bgr.rows; ++r)
    for (int c = 0; c < bgr.cols; ++c) {
      const cv::Vec3b p = bgr.at<cv::Vec3b>(r, c);
      n += p[0] == rgb[2] && p[1] == rgb[1] && p[2] == rgb[0];
    }
  return n;
}

}  // namespace

TEST(Heatmap, TheScaleRunsFromZeroToTheLargestValueWithRoundTicksBetween) {
  const br::ColourScale s = br::colour_scale({0.2, std::nan(""), 3.7, 1.0});
  EXPECT_EQ(s.lo, 0.0);
  EXPECT_EQ(s.hi, 3.7);  // exactly the maximum, as printed
  ASSERT_GE(s.ticks.size(), 3u);
  EXPECT_EQ(s.ticks.front(), 0.0);
  EXPECT_EQ(s.ticks.back(), 3.7);
  for (std::size_t i = 1; i + 1 < s.ticks.size(); ++i) {
    EXPECT_GT(s.ticks[i], s.ticks[i - 1]);
    EXPECT_NEAR(std::fmod(s.ticks[i], 1.0), 0.0, 1e-12);  // steps of 1 for a range of 3.7
  }
  // A fixed top for several pictures, and an all-zero field.
  EXPECT_EQ(br::colour_scale({0.2, 0.5}, 2.0).hi, 2.0);
  EXPECT_EQ(br::colour_scale({0.0, 0.0}).hi, 1.0);
  const br::ColourScale small = br::colour_scale({0.00123});
  EXPECT_EQ(small.ticks.back(), 0.00123);
  EXPECT_GE(small.ticks.size(), 3u);
}

TEST(Heatmap, TheExtremesGetTheEndColours) {
  const br::ColourScale s = br::colour_scale({0.0, 5.0});
  const auto top = br::heat_colour(5.0, s), bottom = br::heat_colour(0.0, s);
  EXPECT_NE(top, bottom);
  EXPECT_EQ(br::heat_colour(1e9, s), top);  // clamped above
  EXPECT_EQ(br::heat_colour(-1, s), bottom);
  EXPECT_EQ(br::heat_colour(std::nan(""), s), bottom);
  EXPECT_NE(br::heat_colour(4.9, s), top);
  // Blue at the bottom, red at the top.
  EXPECT_GT(bottom[2], bottom[0]);
  EXPECT_GT(top[0], top[2]);
}

TEST(Heatmap, TheDistanceHeatMapsScaleIsTheMeasuredMaximum) {
  const br::ReliefMesh mesh = bump_grid(12);
  br::ReliefMesh reference = mesh;
  reference.vertices.col(2) *= 0.5;  // flattened: the top of the bump is the farthest vertex
  const br::SurfaceDistance d = br::surface_distance(mesh, reference);
  const std::size_t worst = static_cast<std::size_t>(
      std::max_element(d.per_vertex.begin(), d.per_vertex.end()) - d.per_vertex.begin());
  EXPECT_EQ(worst, 6u * 13 + 6);  // the bump's top

  br::testing::TempDir dir;
  const br::ColourScale scale = br::write_mesh_heatmap(dir.file("h.png"), mesh, d.per_vertex);
  EXPECT_EQ(scale.hi, d.max);
  EXPECT_EQ(scale.ticks.back(), d.max);
  const br::VertexColours colours = br::heat_colours(d.per_vertex, scale);
  const std::array<std::uint8_t, 3> top = br::heat_colour(scale.hi, scale);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(colours(static_cast<Eigen::Index>(worst), k), top[k]);

  // The coloured PLY carries the same colours, and a mesh reader takes its geometry.
  const std::size_t bytes = br::write_colored_ply(dir.file("c.ply"), mesh, colours);
  EXPECT_EQ(bytes, std::filesystem::file_size(dir.file("c.ply")));
  const auto read = read_ply_colours(dir.file("c.ply"));
  ASSERT_EQ(read.size(), d.per_vertex.size());
  EXPECT_EQ(read[worst], top);
  std::size_t top_coloured = 0;
  for (const auto& c : read) top_coloured += c == top;
  EXPECT_GE(top_coloured, 1u);
  const br::ReliefMesh geometry = br::read_mesh(dir.file("c.ply"));
  EXPECT_EQ(geometry.triangles.rows(), mesh.triangles.rows());

  // The picture shows the colour bar (both end colours) and the relief.
  const cv::Mat picture = cv::imread(dir.file("h.png"), cv::IMREAD_COLOR);
  ASSERT_FALSE(picture.empty());
  EXPECT_GE(picture.cols, 1024);
  EXPECT_GE(count_colour(picture, top), 10u);
  EXPECT_GE(count_colour(picture, br::heat_colour(0, scale)), 10u);
}

TEST(Heatmap, APixelFieldIsDrawnWithItsMaximumInTheTopColour) {
  std::vector<float> field(16, 0.5f);
  field[5] = 2.0f;  // row 1, col 1
  field[0] = std::nanf("");
  br::testing::TempDir dir;
  br::HeatmapOptions options;
  options.size = 64;
  options.title = "appearance error";
  options.units = "degrees";
  const br::ColourScale scale = br::write_pixel_heatmap(dir.file("p.png"), 4, 4, field, options);
  EXPECT_EQ(scale.hi, 2.0);
  const cv::Mat picture = cv::imread(dir.file("p.png"), cv::IMREAD_COLOR);
  ASSERT_FALSE(picture.empty());
  // The maximum's pixel becomes a 16 x 16 block (plus the bar's top rows).
  EXPECT_GE(count_colour(picture, br::heat_colour(2.0, scale)), 256u);
  EXPECT_GE(count_colour(picture, br::heat_colour(0.5, scale)), 14u * 256u);
}

TEST(Heatmap, ALongTitleFitsInThePicture) {
  // Regression: compare's title (two file names and the figures) ran off the right edge.
  std::vector<float> field(16, 0.5f);
  br::testing::TempDir dir;
  br::HeatmapOptions options;
  options.size = 256;
  options.title = std::string(60, 'W');
  br::write_pixel_heatmap(dir.file("p.png"), 4, 4, field, options);
  const cv::Mat picture = cv::imread(dir.file("p.png"), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(picture.empty());
  // The title band (above the picture) has ink, none of it in the last columns.
  int ink = 0, ink_at_edge = 0;
  for (int r = 0; r < 24; ++r)
    for (int c = 0; c < picture.cols; ++c)
      if (picture.at<std::uint8_t>(r, c) < 128) {
        ++ink;
        if (c >= picture.cols - 4) ++ink_at_edge;
      }
  EXPECT_GT(ink, 0);
  EXPECT_EQ(ink_at_edge, 0);
}

TEST(Heatmap, BadRequestsAreRefused) {
  const br::ReliefMesh mesh = bump_grid(2);
  br::testing::TempDir dir;
  const std::vector<double> values(9, 1.0);
  EXPECT_THROW(br::write_mesh_heatmap(dir.file("h.jpg"), mesh, values), br::InvalidInputError);
  EXPECT_THROW(br::write_mesh_heatmap(dir.file("h.png"), mesh, std::vector<double>(3)),
               br::InvalidInputError);
  EXPECT_THROW(br::write_mesh_heatmap(dir.file("h.png"), br::ReliefMesh{}, {}),
               br::InvalidInputError);
  br::HeatmapOptions tiny;
  tiny.size = 2;
  EXPECT_THROW(br::write_mesh_heatmap(dir.file("h.png"), mesh, values, tiny),
               br::InvalidInputError);
  EXPECT_THROW(br::write_pixel_heatmap(dir.file("p.png"), 3, 3, std::vector<float>(8)),
               br::InvalidInputError);
  EXPECT_THROW(br::write_colored_ply(dir.file("c.stl"), mesh, br::VertexColours(9, 3)),
               br::InvalidInputError);
  EXPECT_THROW(br::write_colored_ply(dir.file("c.ply"), mesh, br::VertexColours(4, 3)),
               br::InvalidInputError);
  EXPECT_THROW(br::write_colored_ply(dir.path().string() + "/missing/c.ply", mesh,
                                     br::VertexColours::Zero(9, 3)),
               br::IOError);
  EXPECT_EQ(dir.entries(), 0u);  // nothing half-written
}
