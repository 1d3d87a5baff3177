// Reading normal images: encodings, conventions, background, repairs and every bad input.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "basrelief/io.h"
#include "basrelief/render.h"
#include "test_helpers.h"

namespace br = basrelief;
using br::testing::TempDir;
using br::testing::write_grey_alpha_png;

namespace {

// A scene without mirror symmetry in y: for a y-symmetric one (a dome, a pyramid, a separable
// z = f(x) + g(y)) the flipped normals are integrable too and no data could tell the conventions
// apart.
br::NormalImage asymmetric_scene(int size) {
  return br::render_analytic_normals(br::elliptic_bump(), size, size);
}

br::NormalImage flipped_y(br::NormalImage image) {
  for (auto& n : image.normals) n.y() = -n.y();
  return image;
}

double max_angle_deg(const br::NormalImage& a, const br::NormalImage& b) {
  double worst = 0;
  for (std::size_t i = 0; i < a.normals.size(); ++i) {
    if (!a.foreground[i]) continue;
    const Eigen::Vector3d u = a.normals[i].cast<double>(), v = b.normals[i].cast<double>();
    worst = std::max(worst, std::atan2(u.cross(v).norm(), u.dot(v)) * 180.0 / M_PI);
  }
  return worst;
}

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

}  // namespace

TEST(Io, SixteenBitPngRoundTripKeepsNormalsAndMask) {
  TempDir dir;
  const br::NormalImage image = asymmetric_scene(64);
  br::save_normal_image(dir.file("n.png"), image, 16);
  br::LoadOptions options;
  options.normal_y = br::NormalY::Up;
  br::LoadReport report;
  const br::NormalImage back = br::load_normal_image(dir.file("n.png"), options, &report);
  EXPECT_EQ(report.bits, 16);
  EXPECT_EQ(report.background_from, "alpha");
  EXPECT_EQ(back.foreground, image.foreground);
  EXPECT_LT(max_angle_deg(image, back), 0.01);
}

TEST(Io, EightBitAndExrRoundTrips) {
  TempDir dir;
  const br::NormalImage image = asymmetric_scene(48);
  br::LoadOptions options;
  options.normal_y = br::NormalY::Up;
  br::save_normal_image(dir.file("n8.png"), image, 8);
  EXPECT_LT(max_angle_deg(image, br::load_normal_image(dir.file("n8.png"), options)), 0.7);
  br::save_normal_image(dir.file("n.exr"), image);
  br::LoadReport report;
  const br::NormalImage exr = br::load_normal_image(dir.file("n.exr"), options, &report);
  EXPECT_EQ(report.bits, 32);
  EXPECT_LT(max_angle_deg(image, exr), 1e-3);
}

TEST(Io, AutoDetectsBothYConventions) {
  TempDir dir;
  const br::NormalImage opengl = asymmetric_scene(96);
  br::save_normal_image(dir.file("gl.png"), opengl, 16);
  br::save_normal_image(dir.file("dx.png"), flipped_y(opengl), 16);
  br::LoadReport gl_report, dx_report;
  const br::NormalImage gl = br::load_normal_image(dir.file("gl.png"), {}, &gl_report);
  const br::NormalImage dx = br::load_normal_image(dir.file("dx.png"), {}, &dx_report);
  EXPECT_FALSE(gl_report.flipped_y) << gl_report.normal_y_decision;
  EXPECT_TRUE(dx_report.flipped_y) << dx_report.normal_y_decision;
  EXPECT_LT(gl_report.curl_as_up, 0.5 * gl_report.curl_as_down);
  // Whichever way it was stored, the loaded normals are the y-up ones.
  EXPECT_LT(max_angle_deg(opengl, gl), 0.01);
  EXPECT_LT(max_angle_deg(opengl, dx), 0.01);
}

TEST(Io, ExplicitDownFlipsY) {
  TempDir dir;
  const br::NormalImage opengl = asymmetric_scene(32);
  br::save_normal_image(dir.file("dx.png"), flipped_y(opengl), 16);
  br::LoadOptions options;
  options.normal_y = br::NormalY::Down;
  EXPECT_LT(max_angle_deg(opengl, br::load_normal_image(dir.file("dx.png"), options)), 0.01);
}

TEST(Io, BackgroundRuleFindsBlackAndFlatBorderPixels) {
  TempDir dir;
  // RGB without alpha: a blob on black, with a flat-facing patch inside the object that is not
  // connected to the border and must stay foreground.
  cv::Mat rgb(40, 50, CV_8UC3, cv::Scalar(0, 0, 0));
  cv::circle(rgb, {25, 20}, 12, cv::Scalar(230, 140, 160), cv::FILLED);  // BGR
  cv::circle(rgb, {25, 20}, 3, cv::Scalar(255, 128, 128), cv::FILLED);   // flat, inside
  cv::imwrite(dir.file("black.png"), rgb);
  br::LoadReport report;
  const br::NormalImage image = br::load_normal_image(dir.file("black.png"), {}, &report);
  EXPECT_EQ(report.background_from, "rule");
  EXPECT_EQ(image.foreground[image.index(0, 0)], 0);
  EXPECT_EQ(image.foreground[image.index(25, 20)], 1);
  EXPECT_EQ(image.foreground[image.index(25 + 8, 20)], 1);
  // Flat (128,128,255) ground connected to the border is background too.
  rgb.setTo(cv::Scalar(255, 128, 128));
  cv::circle(rgb, {25, 20}, 12, cv::Scalar(230, 140, 160), cv::FILLED);
  cv::imwrite(dir.file("flat.png"), rgb);
  const br::NormalImage flat = br::load_normal_image(dir.file("flat.png"), {}, &report);
  EXPECT_EQ(flat.foreground[flat.index(0, 0)], 0);
  EXPECT_EQ(flat.foreground[flat.index(25, 20)], 1);
}

TEST(Io, MaskFileOverridesAlpha) {
  TempDir dir;
  const br::NormalImage image = asymmetric_scene(32);
  br::save_normal_image(dir.file("n.png"), image, 16);
  cv::Mat mask(32, 32, CV_8UC1, cv::Scalar(0));
  cv::rectangle(mask, {8, 8}, {15, 15}, cv::Scalar(255), cv::FILLED);
  cv::imwrite(dir.file("mask.png"), mask);
  br::LoadOptions options;
  options.mask_path = dir.file("mask.png");
  br::LoadReport report;
  const br::NormalImage masked = br::load_normal_image(dir.file("n.png"), options, &report);
  EXPECT_EQ(report.background_from, "mask");
  EXPECT_EQ(report.foreground_pixels, 64u);
  cv::imwrite(dir.file("small.png"), cv::Mat(10, 10, CV_8UC1, cv::Scalar(255)));
  options.mask_path = dir.file("small.png");
  EXPECT_THROW(br::load_normal_image(dir.file("n.png"), options), br::InvalidInputError);
}

TEST(Io, InvalidNormalsAreRepairedAndCounted) {
  TempDir dir;
  cv::Mat rgb(20, 20, CV_8UC3, cv::Scalar(255, 128, 128));  // all flat, no border background...
  rgb.at<cv::Vec3b>(5, 5) = {60, 128, 128};                 // n_z < 0
  rgb.at<cv::Vec3b>(6, 6) = {128, 128, 128};                // zero vector
  rgb.at<cv::Vec3b>(7, 7) = {200, 250, 250};                // length 1.3
  cv::imwrite(dir.file("bad.png"), rgb);
  br::LoadOptions options;
  options.background_angle_deg = 0;  // keep every pixel as object
  br::LoadReport report;
  const br::NormalImage image = br::load_normal_image(dir.file("bad.png"), options, &report);
  EXPECT_EQ(report.repaired_pixels, 3u);
  for (const auto& n : image.normals) {
    EXPECT_NEAR(n.norm(), 1.0f, 1e-5f);
    EXPECT_GE(n.z(), options.min_normal_z - 1e-6f);
  }
}

TEST(Io, BadInputsThrowClearErrors) {
  TempDir dir;
  EXPECT_THROW(br::load_normal_image(dir.file("missing.png")), br::IOError);
  write_bytes(dir.file("empty.png"), "");
  EXPECT_THROW(br::load_normal_image(dir.file("empty.png")), br::IOError);
  write_bytes(dir.file("text.png"), "this is not an image\n");
  EXPECT_THROW(br::load_normal_image(dir.file("text.png")), br::IOError);

  br::save_normal_image(dir.file("good.png"), asymmetric_scene(64), 16);
  std::ifstream in(dir.file("good.png"), std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  write_bytes(dir.file("truncated.png"), bytes.substr(0, bytes.size() / 2));
  EXPECT_THROW(br::load_normal_image(dir.file("truncated.png")), br::IOError);

  cv::imwrite(dir.file("grey.png"), cv::Mat(8, 8, CV_8UC1, cv::Scalar(100)));
  EXPECT_THROW(br::load_normal_image(dir.file("grey.png")), br::InvalidInputError);
  write_grey_alpha_png(dir.file("grey-alpha.png"), 8, 8);
  EXPECT_THROW(br::load_normal_image(dir.file("grey-alpha.png")), br::InvalidInputError);
  cv::imwrite(dir.file("grey.tif"), cv::Mat(8, 8, CV_16UC1, cv::Scalar(100)));
  EXPECT_THROW(br::load_normal_image(dir.file("grey.tif")), br::InvalidInputError);

  cv::imwrite(dir.file("black.png"), cv::Mat(8, 8, CV_8UC3, cv::Scalar(0, 0, 0)));
  EXPECT_THROW(br::load_normal_image(dir.file("black.png")), br::InvalidInputError);

  ::setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 0);
  cv::Mat nan_image(8, 8, CV_32FC3, cv::Scalar(0.5, 0.5, 1.0));
  nan_image.at<cv::Vec3f>(3, 3)[1] = std::numeric_limits<float>::quiet_NaN();
  cv::imwrite(dir.file("nan.exr"), nan_image);
  EXPECT_THROW(br::load_normal_image(dir.file("nan.exr")), br::InvalidInputError);
  nan_image.at<cv::Vec3f>(3, 3)[1] = std::numeric_limits<float>::infinity();
  cv::imwrite(dir.file("inf.exr"), nan_image);
  EXPECT_THROW(br::load_normal_image(dir.file("inf.exr")), br::InvalidInputError);

  br::LoadOptions small;
  small.max_pixels = 1000;
  EXPECT_THROW(br::load_normal_image(dir.file("good.png"), small), br::InvalidInputError);
  EXPECT_THROW(br::load_normal_image(dir.path().string()), br::IOError);  // a folder
}

TEST(Io, CurlIsSmallForTrueNormalsLargeForFlipped) {
  const br::NormalImage image = asymmetric_scene(128);
  const double up = br::slope_curl_rms(image, false), down = br::slope_curl_rms(image, true);
  EXPECT_LT(up, 0.1 * down);
}

TEST(Io, ReadMeshRejectsMissingAndFaceless) {
  TempDir dir;
  EXPECT_THROW(br::read_mesh(dir.file("none.obj")), br::IOError);
  write_bytes(dir.file("points.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  EXPECT_ANY_THROW(br::read_mesh(dir.file("points.obj")));
  write_bytes(dir.file("tri.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  const br::ReliefMesh tri = br::read_mesh(dir.file("tri.obj"));
  EXPECT_EQ(tri.vertices.rows(), 3);
  EXPECT_EQ(tri.triangles.rows(), 1);
}
