// Shared geometric queries.
#include <gtest/gtest.h>

#include "basrelief/geometry.h"

namespace br = basrelief;

TEST(Geometry, SamplingAPlaneIsExactAtEveryCoveredCentre) {
  // Two triangles covering [0.5, 9.5] x [0.5, 5.5] of a 10 x 6 image, z = 2x - y + 1.
  br::ReliefMesh m;
  m.vertices.resize(4, 3);
  m.vertices << 0.5, 0.5, 0, 9.5, 0.5, 0, 9.5, 5.5, 0, 0.5, 5.5, 0;
  for (int v = 0; v < 4; ++v) m.vertices(v, 2) = 2 * m.vertices(v, 0) - m.vertices(v, 1) + 1;
  m.triangles.resize(2, 3);
  m.triangles << 0, 1, 2, 0, 2, 3;
  const std::vector<double> z = br::sample_heights_at_pixels(m, 10, 6, -99);
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 10; ++c) {
      const double x = c + 0.5, y = 6 - r - 0.5;
      EXPECT_NEAR(z[static_cast<std::size_t>(r) * 10 + c], 2 * x - y + 1, 1e-12);
    }
  const std::vector<double> bigger = br::sample_heights_at_pixels(m, 12, 6, -99);
  EXPECT_EQ(bigger[11], -99);  // column 11 is not covered
}

TEST(Geometry, EdgeCensusOfTetrahedronAndOpenTriangle) {
  br::Triangles tet(4, 3);
  tet << 0, 2, 1, 0, 1, 3, 1, 2, 3, 0, 3, 2;
  EXPECT_TRUE(br::count_edge_uses(tet).closed_manifold());
  EXPECT_EQ(br::count_edge_uses(tet).edges, 6u);
  br::Triangles flipped = tet;
  std::swap(flipped(0, 1), flipped(0, 2));
  EXPECT_EQ(br::count_edge_uses(flipped).inconsistent, 3u);
  br::Triangles one(1, 3);
  one << 0, 1, 2;
  EXPECT_EQ(br::count_edge_uses(one).boundary, 3u);
  const auto loops = br::boundary_loops(one);
  ASSERT_EQ(loops.size(), 1u);
  EXPECT_EQ(loops[0].size(), 3u);
}

TEST(Geometry, SignedVolumeOfUnitCube) {
  br::ReliefMesh cube;
  cube.vertices.resize(8, 3);
  for (int i = 0; i < 8; ++i) cube.vertices.row(i) << (i & 1), (i >> 1 & 1), (i >> 2 & 1);
  cube.triangles.resize(12, 3);
  cube.triangles << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2,
      2, 4, 6, 1, 3, 5, 3, 7, 5;
  EXPECT_TRUE(br::count_edge_uses(cube.triangles).closed_manifold());
  EXPECT_NEAR(br::signed_volume(cube), 1.0, 1e-12);
}
