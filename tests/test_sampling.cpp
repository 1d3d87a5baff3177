// The full pixel grid as a planar mesh.
#include <gtest/gtest.h>

#include "basrelief/geometry.h"
#include "basrelief/render.h"
#include "basrelief/sampling.h"

namespace br = basrelief;

namespace {
double signed_area(const br::PlanarMesh& m, Eigen::Index f) {
  const Eigen::Vector2d a = m.vertices.row(m.triangles(f, 0)), b = m.vertices.row(m.triangles(f, 1)),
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
  const std::size_t fixed = static_cast<std::size_t>(std::count(mesh.fixed.begin(), mesh.fixed.end(), 1));
  EXPECT_EQ(static_cast<std::size_t>(mesh.vertices.rows()) - fixed, foreground);
  EXPECT_GT(fixed, 0u);
  EXPECT_LT(mesh.vertices.rows(), 40 * 40);
  // Every triangle touches the object; every fixed vertex is next to it (within one pixel).
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    bool touches = false;
    for (int k = 0; k < 3; ++k) touches |= !mesh.fixed[static_cast<std::size_t>(mesh.triangles(f, k))];
    ASSERT_TRUE(touches);
  }
}

TEST(Sampling, ImagesWithoutObjectAreRejected) {
  br::NormalImage image = br::render_analytic_normals(br::spherical_cap(), 8, 8);
  std::fill(image.foreground.begin(), image.foreground.end(), 0);
  EXPECT_THROW(br::full_grid_mesh(image), br::InvalidInputError);
}
