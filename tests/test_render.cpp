// Rendering models to normal images, on meshes the tests build.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <set>
#include <tuple>

#include "basrelief/io.h"
#include "basrelief/render.h"

namespace br = basrelief;

namespace {

br::ReliefMesh box(double sx, double sy, double sz) {
  br::ReliefMesh m;
  m.vertices.resize(8, 3);
  for (int i = 0; i < 8; ++i)
    m.vertices.row(i) << (i & 1 ? sx : -sx), (i & 2 ? sy : -sy), (i & 4 ? sz : -sz);
  m.triangles.resize(12, 3);
  m.triangles << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2,
      4, 6, 1, 3, 5, 3, 7, 5;
  return m;
}

// Where pixel (c, r) of a render centred on the origin looks, in camera coordinates.
Eigen::Vector2d pixel_position(const br::RenderedModel& m, int c, int r) {
  return {(c + 0.5 - 0.5 * m.image.width) * m.pixel_size,
          (0.5 * m.image.height - r - 0.5) * m.pixel_size};
}

}  // namespace

TEST(Render, SphereNormalsDepthAndSilhouetteMatchTheAnalyticSphere) {
  const br::ReliefMesh sphere = br::uv_sphere(128, 64);
  br::RenderOptions options;
  options.size = 160;
  const br::RenderedModel m = br::render_model(sphere, options);
  ASSERT_EQ(m.image.width, 160);
  ASSERT_EQ(m.image.height, 160);
  double worst = 0;
  int checked = 0, silhouette_mismatch = 0;
  for (int r = 0; r < m.image.height; ++r)
    for (int c = 0; c < m.image.width; ++c) {
      const Eigen::Vector2d p = pixel_position(m, c, r);
      const double rr = p.squaredNorm();
      const std::size_t i = m.image.index(c, r);
      // The mask is the projected disc, give or take the pixels the polygonal rim cuts.
      if ((rr < 0.98) != (m.image.foreground[i] != 0) && std::abs(std::sqrt(rr) - 1) > 0.02)
        ++silhouette_mismatch;
      if (rr > 0.8 || !m.image.foreground[i]) continue;  // away from the silhouette
      const Eigen::Vector3d truth(p.x(), p.y(), std::sqrt(1 - rr));
      const Eigen::Vector3d n = m.image.normals[i].cast<double>();
      worst = std::max(worst, std::atan2(n.cross(truth).norm(), n.dot(truth)) * 180 / M_PI);
      EXPECT_NEAR(m.depth[i], 1.0 + truth.z(), 0.005);
      ++checked;
    }
  EXPECT_GT(checked, 10000);
  EXPECT_LT(worst, 1.0);
  EXPECT_EQ(silhouette_mismatch, 0);
}

TEST(Render, YIsUpAndNormalsPointTheirWay) {
  // A quad tilted to face up and toward the viewer, n = (0, 0.6, 0.8), and narrower at the top.
  br::ReliefMesh quad;
  quad.vertices.resize(4, 3);
  quad.vertices << -1, 0, 0, 1, 0, 0, 0.2, 0.8, -0.6, -0.2, 0.8, -0.6;
  quad.triangles.resize(2, 3);
  quad.triangles << 0, 1, 2, 0, 2, 3;
  br::RenderOptions options;
  options.size = 100;
  const br::RenderedModel m = br::render_model(quad, options);
  int top = 0, bottom = 0;
  for (int c = 0; c < m.image.width; ++c) {
    top += m.image.foreground[m.image.index(c, 10)];
    bottom += m.image.foreground[m.image.index(c, m.image.height - 10)];
  }
  EXPECT_LT(top, bottom);  // row 0 is the top of the image: the narrow end
  const Eigen::Vector3f n = m.image.normals[m.image.index(m.image.width / 2, m.image.height / 2)];
  EXPECT_NEAR(n.y(), 0.6f, 1e-4f);
  EXPECT_NEAR(n.z(), 0.8f, 1e-4f);
  EXPECT_NEAR(n.x(), 0.0f, 1e-4f);
}

TEST(Render, NamedViewsLookAlongTheirAxes) {
  const br::ReliefMesh b = box(2.0, 1.0, 0.5);  // 4 wide, 2 high, 1 deep
  struct Case {
    const char* view;
    double aspect;  // width / height of the silhouette
  };
  for (const Case& k : {Case{"front", 2.0}, Case{"back", 2.0}, Case{"left", 0.5},
                        Case{"right", 0.5}, Case{"top", 4.0}, Case{"bottom", 4.0}}) {
    br::RenderOptions options;
    options.size = 200;
    options.margin = 0;
    options.flat = true;  // a box's smooth vertex normals blend its faces
    options.view = k.view;
    const br::RenderedModel m = br::render_model(b, options);
    EXPECT_NEAR(static_cast<double>(m.image.width) / m.image.height, k.aspect, 0.05) << k.view;
    // Every view sees a face straight on.
    const Eigen::Vector3f n = m.image.normals[m.image.index(m.image.width / 2, m.image.height / 2)];
    EXPECT_NEAR(n.z(), 1.0f, 1e-5f) << k.view;
  }
  // Azimuth 90 is the right view.
  br::RenderOptions angles;
  angles.size = 200;
  angles.margin = 0;
  angles.use_angles = true;
  angles.azimuth_deg = 90;
  const br::RenderedModel m = br::render_model(b, angles);
  EXPECT_NEAR(static_cast<double>(m.image.width) / m.image.height, 0.5, 0.05);
}

TEST(Render, EveryViewOfAZUpModelIsThatOfItsYUpTwin) {
  // Regression: --up 0,0,1 failed with the default view ("looks along the up vector") and the
  // named views did not turn with the up axis. A model turned so that its up is +z, rendered
  // with up = z, must give the image of the original with up = y, for every view and angle.
  const br::ReliefMesh y_up = box(2.0, 1.0, 0.5);
  br::ReliefMesh z_up = y_up;
  const Eigen::Matrix3d turn =
      Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  for (Eigen::Index v = 0; v < z_up.vertices.rows(); ++v)
    z_up.vertices.row(v) = (turn * y_up.vertices.row(v).transpose()).transpose();
  ASSERT_NEAR((turn * Eigen::Vector3d::UnitY() - Eigen::Vector3d::UnitZ()).norm(), 0, 1e-12);
  for (const char* view : {"front", "back", "left", "right", "top", "bottom", "angles"}) {
    br::RenderOptions options;
    options.size = 96;
    options.flat = true;
    options.view = std::string(view) == "angles" ? "front" : view;
    options.use_angles = std::string(view) == "angles";
    options.azimuth_deg = 30;
    options.elevation_deg = 20;
    const br::RenderedModel a = br::render_model(y_up, options);
    options.up = Eigen::Vector3d::UnitZ();
    const br::RenderedModel b = br::render_model(z_up, options);
    ASSERT_EQ(a.image.width, b.image.width) << view;
    ASSERT_EQ(a.image.height, b.image.height) << view;
    std::size_t differ = 0;
    for (std::size_t i = 0; i < a.image.pixel_count(); ++i)
      if (a.image.foreground[i] != b.image.foreground[i] ||
          (a.image.normals[i] - b.image.normals[i]).norm() > 1e-4f)
        ++differ;
    // Rays at a silhouette may hit or miss by rounding.
    EXPECT_LE(differ, a.image.pixel_count() / 200) << view;
  }
}

TEST(Render, FlatNormalsAreFacetNormals) {
  const br::ReliefMesh sphere = br::uv_sphere(12, 6);
  br::RenderOptions options;
  options.size = 64;
  options.flat = true;
  const br::RenderedModel m = br::render_model(sphere, options);
  // Few facets, so few distinct normals.
  std::set<std::tuple<int, int, int>> distinct;
  for (std::size_t i = 0; i < m.image.normals.size(); ++i)
    if (m.image.foreground[i])
      distinct.emplace(std::lround(m.image.normals[i].x() * 1e4),
                       std::lround(m.image.normals[i].y() * 1e4),
                       std::lround(m.image.normals[i].z() * 1e4));
  EXPECT_LE(distinct.size(), 72u);
}

TEST(Render, BadModelsAndViewsAreRejected) {
  br::ReliefMesh empty;
  EXPECT_THROW(br::render_model(empty), br::InvalidInputError);
  br::ReliefMesh nan_model = box(1, 1, 1);
  nan_model.vertices(3, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(br::render_model(nan_model), br::InvalidInputError);
  br::RenderOptions along_up;
  along_up.use_angles = true;
  along_up.elevation_deg = 90;
  EXPECT_THROW(br::render_model(box(1, 1, 1), along_up), br::InvalidInputError);
  br::RenderOptions huge;
  huge.size = 1 << 20;
  EXPECT_THROW(br::render_model(box(1, 1, 1), huge), br::InvalidInputError);
  br::ReliefMesh flat = box(1, 1, 1);
  flat.vertices.setZero();
  EXPECT_THROW(br::render_model(flat), br::InvalidInputError);
}

TEST(Render, SharedModelsRenderEndToEnd) {
  const std::string root = std::string(BASRELIEF_DATA_DIR) + "/models/";
  int rendered = 0;
  for (const char* name : {"bunny-libigl.off", "max-planck-decimated.obj", "penny.glb"}) {
    if (!std::filesystem::exists(root + name)) continue;
    br::RenderOptions options;
    options.size = 128;
    const br::RenderedModel m = br::render_model(br::read_mesh(root + name), options);
    const auto object = std::count(m.image.foreground.begin(), m.image.foreground.end(), 1);
    EXPECT_GT(object, 128 * 128 / 10) << name;
    ++rendered;
  }
  if (rendered == 0) GTEST_SKIP() << "../shared/data/models is not there";
}
