// Reading normal images: encodings, conventions, background, repairs and every bad input.
#include <Imath/half.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfOutputFile.h>
#include <ImfTiledOutputFile.h>
#include <gtest/gtest.h>
#include <omp.h>

#include <Eigen/Geometry>
#include <cstring>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "basrelief/export.h"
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

std::vector<std::uint8_t> file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void expect_same_image(const br::NormalImage& a, const br::NormalImage& b,
                       const std::string& what) {
  ASSERT_EQ(a.width, b.width) << what;
  ASSERT_EQ(a.height, b.height) << what;
  EXPECT_TRUE(a.foreground == b.foreground) << what;
  std::size_t differ = 0;
  for (std::size_t i = 0; i < a.normals.size(); ++i) differ += a.normals[i] != b.normals[i];
  EXPECT_EQ(differ, 0u) << what << ": normals differ";
}

void expect_same_report(const br::LoadReport& a, const br::LoadReport& b, const std::string& what) {
  EXPECT_EQ(a.channels, b.channels) << what;
  EXPECT_EQ(a.bits, b.bits) << what;
  EXPECT_EQ(a.background_from, b.background_from) << what;
  EXPECT_EQ(a.foreground_pixels, b.foreground_pixels) << what;
  EXPECT_EQ(a.repaired_pixels, b.repaired_pixels) << what;
  EXPECT_EQ(a.flipped_y, b.flipped_y) << what;
  EXPECT_EQ(a.normal_y_decision, b.normal_y_decision) << what;
}

// A float EXR holding the raw components in [-1,1] (BGR, as OpenCV writes), written by OpenCV so
// that the reader is checked against another implementation. Background pixels hold (0,0,1).
void write_raw_component_exr(const std::string& path, const br::NormalImage& image, bool alpha) {
  ::setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 0);  // test process only: OpenCV writes the fixture
  cv::Mat raw(image.height, image.width, alpha ? CV_32FC4 : CV_32FC3);
  for (int r = 0; r < image.height; ++r)
    for (int c = 0; c < image.width; ++c) {
      const std::size_t i = image.index(c, r);
      const Eigen::Vector3f n = image.foreground[i] ? image.normals[i] : Eigen::Vector3f::UnitZ();
      float* px = raw.ptr<float>(r) + c * raw.channels();
      px[0] = n.z();
      px[1] = n.y();
      px[2] = n.x();
      if (alpha) px[3] = image.foreground[i] ? 1.0f : 0.0f;
    }
  ASSERT_TRUE(cv::imwrite(path, raw));
}

// The file's samples as OpenCV decodes them, reordered to R, G, B(, A): what a caller holding a
// numpy array of the same image would pass.
struct Samples {
  cv::Mat rgb;
  br::PixelSamples view() const {
    br::PixelSamples s;
    s.data = rgb.data;
    s.size_bytes = rgb.total() * rgb.elemSize();
    s.width = rgb.cols;
    s.height = rgb.rows;
    s.channels = rgb.channels();
    switch (rgb.depth()) {
      case CV_8U:
        s.type = br::SampleType::UInt8;
        break;
      case CV_16U:
        s.type = br::SampleType::UInt16;
        break;
      case CV_32F:
        s.type = br::SampleType::Float32;
        break;
      default:
        s.type = br::SampleType::Float64;
    }
    return s;
  }
};

Samples samples_of(const std::string& path, bool as_double = false) {
  ::setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 0);  // test process only: OpenCV reads the fixture
  const cv::Mat stored = cv::imread(path, cv::IMREAD_UNCHANGED);
  Samples s;
  cv::cvtColor(stored, s.rgb, stored.channels() == 4 ? cv::COLOR_BGRA2RGBA : cv::COLOR_BGR2RGB);
  if (as_double) s.rgb.convertTo(s.rgb, CV_MAKETYPE(CV_64F, s.rgb.channels()));
  return s;
}

// Runs f, which must throw one of the library's input errors (never another exception or a
// crash); returns the message.
template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const br::IOError& e) {
    return e.what();
  } catch (const br::InvalidInputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "unexpected exception: " << e.what();
    return e.what();
  }
  ADD_FAILURE() << "no exception";
  return "";
}

// A PNG of nothing but a header claiming width x height RGB pixels (valid chunk CRCs).
std::vector<std::uint8_t> png_header_only(std::uint32_t width, std::uint32_t height) {
  std::string png("\x89PNG\r\n\x1a\n", 8);
  auto be32 = [](std::string& s, std::uint32_t v) {
    for (int k = 3; k >= 0; --k) s.push_back(static_cast<char>((v >> (8 * k)) & 0xff));
  };
  auto chunk = [&](const char* type, const std::string& data) {
    be32(png, static_cast<std::uint32_t>(data.size()));
    const std::string body = std::string(type, 4) + data;
    png += body;
    be32(png, static_cast<std::uint32_t>(crc32(0, reinterpret_cast<const Bytef*>(body.data()),
                                               static_cast<uInt>(body.size()))));
  };
  std::string ihdr;
  be32(ihdr, width);
  be32(ihdr, height);
  ihdr += std::string("\x08\x02\x00\x00\x00", 5);  // 8-bit RGB
  chunk("IHDR", ihdr);
  chunk("IEND", "");
  return {png.begin(), png.end()};
}

// A little-endian TIFF whose only directory claims width x height 8-bit RGB pixels, and no data.
std::vector<std::uint8_t> tiff_header_only(std::uint32_t width, std::uint32_t height) {
  std::vector<std::uint8_t> t = {'I', 'I', 42, 0, 8, 0, 0, 0};
  auto le = [&](std::uint64_t v, int bytes) {
    for (int k = 0; k < bytes; ++k) t.push_back(static_cast<std::uint8_t>((v >> (8 * k)) & 0xff));
  };
  le(3, 2);  // entries
  for (auto [tag, value] : {std::pair{256u, width}, std::pair{257u, height}, std::pair{277u, 3u}}) {
    le(tag, 2);
    le(4, 2);  // LONG
    le(1, 4);
    le(value, 4);
  }
  le(0, 4);  // no next directory
  return t;
}

// An uncompressed 4 x 4 8-bit RGB TIFF with its directory first and the strip last (OpenCV puts
// the directory last), pixel (c, r) = (100 + 10 c, 100 + 10 r, 230).
std::vector<std::uint8_t> directory_first_tiff() {
  std::vector<std::uint8_t> t = {'I', 'I', 42, 0, 8, 0, 0, 0};
  auto le = [&](std::uint64_t v, int bytes) {
    for (int k = 0; k < bytes; ++k) t.push_back(static_cast<std::uint8_t>((v >> (8 * k)) & 0xff));
  };
  const std::uint32_t bits_at = 8 + 2 + 10 * 12 + 4, strip_at = bits_at + 6;
  le(10, 2);
  const std::uint32_t entries[10][3] = {
      {256, 3, 4},        {257, 3, 4}, {258, 3, bits_at}, {259, 3, 1},  {262, 3, 2},
      {273, 4, strip_at}, {277, 3, 3}, {278, 3, 4},       {279, 4, 48}, {284, 3, 1}};
  for (const auto& [tag, type, value] : entries) {
    le(tag, 2);
    le(type, 2);
    le(tag == 258 ? 3 : 1, 4);
    le(value, type == 3 && tag != 258 ? 2 : 4);
    if (type == 3 && tag != 258) le(0, 2);
  }
  le(0, 4);
  for (int k = 0; k < 3; ++k) le(8, 2);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c)
      for (int v : {100 + 10 * c, 100 + 10 * r, 230}) t.push_back(static_cast<std::uint8_t>(v));
  return t;
}

// An EXR header (magic, version, attributes) whose data window is width x height, and no pixels.
std::vector<std::uint8_t> exr_header_only(std::int32_t width, std::int32_t height) {
  std::vector<std::uint8_t> e = {0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0};
  auto text = [&](const std::string& s) {
    for (char c : s) e.push_back(static_cast<std::uint8_t>(c));
    e.push_back(0);
  };
  auto le32 = [&](std::int32_t v) {
    for (int k = 0; k < 4; ++k) e.push_back(static_cast<std::uint8_t>((v >> (8 * k)) & 0xff));
  };
  text("dataWindow");
  text("box2i");
  le32(16);
  for (std::int32_t v : {0, 0, width - 1, height - 1}) le32(v);
  e.push_back(0);
  return e;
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

// Above 64k pixels the samples are read on all threads (and the common PNG's buffer touched on
// all first): the image is the same, bit for bit, as on one thread, and the same as saved.
TEST(Io, ALargeImageReadsTheSameOnOneThreadAndOnTwo) {
  TempDir dir;
  const br::NormalImage image = asymmetric_scene(320);
  ASSERT_GE(image.pixel_count(), std::size_t{1} << 16);
  for (int bits : {8, 16}) {
    const std::string path = dir.file("n" + std::to_string(bits) + ".png");
    br::save_normal_image(path, image, bits);
    br::LoadOptions options;
    options.normal_y = br::NormalY::Up;
    const int before = omp_get_max_threads();
    omp_set_num_threads(1);
    br::LoadReport one_report, two_report;
    const br::NormalImage one = br::load_normal_image(path, options, &one_report);
    omp_set_num_threads(2);
    const br::NormalImage two = br::load_normal_image(path, options, &two_report);
    omp_set_num_threads(before);
    ASSERT_EQ(one.normals.size(), two.normals.size()) << bits;
    EXPECT_EQ(0, std::memcmp(one.normals.data(), two.normals.data(),
                             one.normals.size() * sizeof(Eigen::Vector3f)))
        << bits;
    EXPECT_EQ(one.foreground, two.foreground) << bits;
    EXPECT_EQ(one.foreground, image.foreground) << bits;
    EXPECT_EQ(one_report.repaired_pixels, two_report.repaired_pixels) << bits;
    EXPECT_LT(max_angle_deg(image, two), bits == 16 ? 0.01 : 0.5) << bits;
  }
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

// The loader computes both readings' curl in one pass (normal_image.cpp): each must be the
// public slope_curl_rms of the loaded image bit for bit (the flipped reading of a flipped image is
// the stored one). Slopes beyond the clamp (max_slope 5) included: a steep sphere's rim.
TEST(Io, TheLoadersCurlsAreSlopeCurlRmsOfBothReadings) {
  TempDir dir;
  br::NormalImage steep = br::render_analytic_normals(br::spherical_cap(0.45, 0.9), 80, 70);
  for (const br::NormalImage& stored :
       {asymmetric_scene(96), flipped_y(asymmetric_scene(96)), steep}) {
    br::save_normal_image(dir.file("n.png"), stored, 16);
    br::LoadReport report;
    const br::NormalImage loaded = br::load_normal_image(dir.file("n.png"), {}, &report);
    ASSERT_GT(report.curl_as_up + report.curl_as_down, 0.0);
    EXPECT_EQ(report.curl_as_up, br::slope_curl_rms(loaded, report.flipped_y));
    EXPECT_EQ(report.curl_as_down, br::slope_curl_rms(loaded, !report.flipped_y));
  }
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
  options.background.mode = br::BackgroundMode::None;  // keep every pixel as object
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

// The file formats the reader knows, each written by the library (or, for raw components, an RGB
// PNG and a TIFF of OpenCV's layout, by OpenCV), with what a decoder must find in them.
struct Fixture {
  std::string file;
  int bits;
  std::string background_from;
};

std::vector<Fixture> write_fixtures(const TempDir& dir, const br::NormalImage& image) {
  br::save_normal_image(dir.file("n8.png"), image, 8);
  br::save_normal_image(dir.file("n16.png"), image, 16);
  br::save_normal_image(dir.file("n16.tif"), image, 16);
  br::save_normal_image(dir.file("n8.tif"), image, 8);
  br::save_normal_image(dir.file("unit.exr"), image);
  write_raw_component_exr(dir.file("raw.exr"), image, false);
  write_raw_component_exr(dir.file("raw-alpha.exr"), image, true);
  // No alpha: the background comes from the rule (black pixels connected to the border).
  cv::Mat rgb(image.height, image.width, CV_8UC3);
  for (int r = 0; r < image.height; ++r)
    for (int c = 0; c < image.width; ++c) {
      const std::size_t i = image.index(c, r);
      const Eigen::Vector3f e = image.foreground[i]
                                    ? Eigen::Vector3f((image.normals[i].array() + 1) * 127.5f)
                                    : Eigen::Vector3f::Zero();
      rgb.at<cv::Vec3b>(r, c) =
          cv::Vec3b(cv::saturate_cast<uchar>(e.z()), cv::saturate_cast<uchar>(e.y()),
                    cv::saturate_cast<uchar>(e.x()));
    }
  cv::imwrite(dir.file("rgb.png"), rgb);
  // OpenCV's TIFF: 16-bit B, G, R, A stored as R, G, B and a fourth sample without ExtraSamples.
  cv::Mat bgra(image.height, image.width, CV_16UC4);
  for (int r = 0; r < image.height; ++r)
    for (int c = 0; c < image.width; ++c) {
      const std::size_t i = image.index(c, r);
      const Eigen::Vector3f e = image.foreground[i]
                                    ? Eigen::Vector3f((image.normals[i].array() + 1) * 32767.5f)
                                    : Eigen::Vector3f::Zero();
      bgra.at<cv::Vec4w>(r, c) = cv::Vec4w(
          cv::saturate_cast<std::uint16_t>(e.z()), cv::saturate_cast<std::uint16_t>(e.y()),
          cv::saturate_cast<std::uint16_t>(e.x()), image.foreground[i] ? 65535 : 0);
    }
  cv::imwrite(dir.file("opencv16.tif"), bgra);
  return {{"n8.png", 8, "alpha"},         {"n16.png", 16, "alpha"},  {"n16.tif", 16, "alpha"},
          {"n8.tif", 8, "alpha"},         {"unit.exr", 32, "alpha"}, {"raw.exr", 32, "rule"},
          {"raw-alpha.exr", 32, "alpha"}, {"rgb.png", 8, "rule"},    {"opencv16.tif", 16, "alpha"}};
}

TEST(Io, DecodingBytesEqualsLoadingTheFile) {
  TempDir dir;
  const br::NormalImage image = asymmetric_scene(40);
  for (const Fixture& f : write_fixtures(dir, image)) {
    for (br::NormalY y : {br::NormalY::Auto, br::NormalY::Down}) {
      br::LoadOptions options;
      options.normal_y = y;
      br::LoadReport from_file, from_bytes;
      const br::NormalImage a = br::load_normal_image(dir.file(f.file), options, &from_file);
      const std::vector<std::uint8_t> bytes = file_bytes(dir.file(f.file));
      const br::NormalImage b =
          br::decode_normal_image(bytes.data(), bytes.size(), options, &from_bytes);
      expect_same_image(a, b, f.file);
      expect_same_report(from_file, from_bytes, f.file);
      EXPECT_EQ(from_file.bits, f.bits) << f.file;
      EXPECT_EQ(from_file.background_from, f.background_from) << f.file;
    }
    // And the file holds the scene (8 bits quantise, floats do not).
    br::LoadOptions up;
    up.normal_y = br::NormalY::Up;
    const br::NormalImage loaded = br::load_normal_image(dir.file(f.file), up);
    EXPECT_LT(max_angle_deg(loaded, image), f.bits == 8    ? 0.7
                                            : f.bits == 16 ? 0.01
                                                           : 1e-3)
        << f.file;
  }
}

TEST(Io, SamplesGiveTheSameImageAsTheFile) {
  TempDir dir;
  const br::NormalImage image = asymmetric_scene(40);
  for (const Fixture& f : write_fixtures(dir, image)) {
    for (bool as_double : {false, true}) {
      if (as_double && f.bits != 32) continue;
      const Samples samples = samples_of(dir.file(f.file), as_double);
      br::LoadReport from_file, from_samples;
      const br::NormalImage a = br::load_normal_image(dir.file(f.file), {}, &from_file);
      const br::NormalImage b = br::normal_image_from_samples(samples.view(), {}, &from_samples);
      const std::string what = f.file + (as_double ? " as double" : "");
      expect_same_image(a, b, what);
      from_samples.bits = as_double ? 32 : from_samples.bits;  // the only thing that differs
      expect_same_report(from_file, from_samples, what);
    }
  }
}

TEST(Io, FloatEncodingOfSamplesIsHonoured) {
  // Every pixel holds the same numbers; read as components or as channel values they are
  // different normals, known in closed form.
  const Eigen::Vector3f v(0.36f, 0.48f, 0.8f);
  std::vector<float> rgb(4 * 4 * 3);
  for (std::size_t i = 0; i < rgb.size(); ++i) rgb[i] = v[static_cast<int>(i % 3)];
  br::PixelSamples s;
  s.data = rgb.data();
  s.size_bytes = rgb.size() * sizeof(float);
  s.width = s.height = 4;
  s.type = br::SampleType::Float32;
  br::LoadOptions options;
  options.normal_y = br::NormalY::Up;
  options.background.mode = br::BackgroundMode::None;
  s.float_encoding = br::FloatEncoding::Components;
  const br::NormalImage components = br::normal_image_from_samples(s, options);
  s.float_encoding = br::FloatEncoding::Unit;
  const br::NormalImage unit = br::normal_image_from_samples(s, options);
  s.float_encoding = br::FloatEncoding::Auto;  // no negative value: read as channel values
  const br::NormalImage automatic = br::normal_image_from_samples(s, options);
  const Eigen::Vector3f expected_unit = (2.0f * v.array() - 1.0f).matrix().normalized();
  for (std::size_t i = 0; i < 16; ++i) {
    EXPECT_LT((components.normals[i] - v).norm(), 1e-6f);
    EXPECT_LT((unit.normals[i] - expected_unit).norm(), 1e-6f);
    EXPECT_EQ(automatic.normals[i], unit.normals[i]);
  }
  // Negated, Auto sees negative values and reads components.
  for (float& x : rgb) x = -x;
  rgb[2] = 0.8f;  // keep n_z > 0 where it is checked below
  const br::NormalImage negative = br::normal_image_from_samples(s, options);
  EXPECT_LT((negative.normals[0] - Eigen::Vector3f(-0.36f, -0.48f, 0.8f)).norm(), 1e-6f);
}

TEST(Io, MaskAsFileBytesOrPixelsGivesTheSameForeground) {
  TempDir dir;
  const br::NormalImage image = asymmetric_scene(32);
  br::save_normal_image(dir.file("n.png"), image, 16);
  cv::Mat mask(32, 32, CV_8UC1, cv::Scalar(0));
  cv::rectangle(mask, {8, 8}, {15, 15}, cv::Scalar(255), cv::FILLED);
  cv::imwrite(dir.file("mask.png"), mask);
  ::setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 0);  // test process only: OpenCV writes the fixtures
  cv::Mat float_mask;
  mask.convertTo(float_mask, CV_32F, 1.0 / 255);
  cv::imwrite(dir.file("mask-grey.exr"), float_mask);  // a Y channel
  cv::Mat colour_mask;
  cv::cvtColor(float_mask, colour_mask, cv::COLOR_GRAY2BGR);
  cv::imwrite(dir.file("mask-rgb.exr"), colour_mask);  // R, G, B channels

  std::vector<std::uint8_t> expected(32 * 32, 0);
  for (int r = 8; r < 16; ++r)
    for (int c = 8; c < 16; ++c) expected[static_cast<std::size_t>(r) * 32 + c] = 1;

  const std::vector<std::uint8_t> bytes = file_bytes(dir.file("n.png"));
  for (const char* file : {"mask.png", "mask-grey.exr", "mask-rgb.exr"}) {
    br::LoadOptions by_path, by_bytes;
    by_path.mask_path = dir.file(file);
    by_bytes.mask_file_bytes = file_bytes(dir.file(file));
    br::LoadReport report;
    const br::NormalImage a = br::load_normal_image(dir.file("n.png"), by_path, &report);
    EXPECT_EQ(report.background_from, "mask");
    EXPECT_TRUE(a.foreground == expected) << file;
    const br::NormalImage b = br::decode_normal_image(bytes.data(), bytes.size(), by_bytes);
    expect_same_image(a, b, file);
  }
  br::LoadOptions by_pixels;
  by_pixels.mask_pixels = expected;
  for (auto& flag : by_pixels.mask_pixels) flag *= 7;  // nonzero = object
  const br::NormalImage c = br::load_normal_image(dir.file("n.png"), by_pixels);
  EXPECT_TRUE(c.foreground == expected);
  // The samples path takes the same mask options.
  const br::NormalImage d =
      br::normal_image_from_samples(samples_of(dir.file("n.png")).view(), by_pixels);
  expect_same_image(c, d, "samples with mask pixels");
}

TEST(Io, MaskGivenWronglyIsRefusedNamingItsField) {
  TempDir dir;
  br::save_normal_image(dir.file("n.png"), asymmetric_scene(32), 16);
  cv::imwrite(dir.file("small.png"), cv::Mat(10, 10, CV_8UC1, cv::Scalar(255)));
  auto parameter_of = [&](const br::LoadOptions& options) -> std::string {
    try {
      br::load_normal_image(dir.file("n.png"), options);
    } catch (const br::InvalidInputError& e) {
      EXPECT_EQ(std::string(e.what()).find("--"), std::string::npos) << e.what();
      return e.parameter();
    }
    return "no InvalidInputError";
  };
  br::LoadOptions two_ways;
  two_ways.mask_path = dir.file("small.png");
  two_ways.mask_pixels.assign(32 * 32, 1);
  EXPECT_EQ(parameter_of(two_ways), "mask_pixels");
  br::LoadOptions short_pixels;
  short_pixels.mask_pixels.assign(31 * 32, 1);
  EXPECT_EQ(parameter_of(short_pixels), "mask_pixels");
  br::LoadOptions small_bytes;
  small_bytes.mask_file_bytes = file_bytes(dir.file("small.png"));
  EXPECT_EQ(parameter_of(small_bytes), "mask_file_bytes");
  br::LoadOptions small_file;
  small_file.mask_path = dir.file("small.png");
  EXPECT_EQ(parameter_of(small_file), "mask_path");
  // A huge mask is refused from its header, before it is decoded.
  br::LoadOptions huge;
  huge.mask_file_bytes = png_header_only(200000, 200000);
  EXPECT_EQ(parameter_of(huge), "mask_file_bytes");
  br::LoadOptions garbage;
  garbage.mask_file_bytes = {1, 2, 3, 4, 5};
  EXPECT_THROW(br::load_normal_image(dir.file("n.png"), garbage), br::IOError);
}

TEST(Io, ImagesOverTheLimitAreRefusedFromTheirHeader) {
  // Headers claiming 20000 x 20000 pixels with no data behind them: without the header check
  // they would reach a decoder (and fail as unreadable, after allocating for them).
  for (const auto& [what, bytes] : {std::pair{"PNG", png_header_only(20000, 20000)},
                                    std::pair{"TIFF", tiff_header_only(20000, 20000)},
                                    std::pair{"EXR", exr_header_only(20000, 20000)}}) {
    try {
      br::decode_normal_image(bytes.data(), bytes.size());
      ADD_FAILURE() << what << ": accepted";
    } catch (const br::InvalidInputError& e) {
      EXPECT_EQ(e.parameter(), "max_pixels") << what;
      EXPECT_EQ(std::string(e.what()),
                "the image is 20000 x 20000 pixels, more than the limit of 16777216")
          << what;
    } catch (const std::exception& e) {
      ADD_FAILURE() << what << ": " << e.what();
    }
  }
  // Raw samples too, before their size is used.
  std::vector<std::uint8_t> rgb(3 * 64 * 64, 128);
  br::PixelSamples s;
  s.data = rgb.data();
  s.size_bytes = rgb.size();
  s.width = s.height = 64;
  br::LoadOptions small;
  small.max_pixels = 1000;
  try {
    br::normal_image_from_samples(s, small);
    ADD_FAILURE() << "samples over the limit accepted";
  } catch (const br::InvalidInputError& e) {
    EXPECT_EQ(e.parameter(), "max_pixels");
  }
}

TEST(Io, BadSamplesAreRefused) {
  std::vector<std::uint16_t> rgba(4 * 8 * 8, 40000);
  br::PixelSamples s;
  s.data = rgba.data();
  s.size_bytes = rgba.size() * sizeof(std::uint16_t);
  s.width = s.height = 8;
  s.channels = 4;
  s.type = br::SampleType::UInt16;
  // One colour everywhere is all background by the border rule: keep every pixel, so that each
  // change below is refused for its own reason.
  br::LoadOptions keep;
  keep.background.mode = br::BackgroundMode::None;
  EXPECT_NO_THROW(br::normal_image_from_samples(s, keep));
  for (auto change : std::vector<std::function<void(br::PixelSamples&)>>{
           [](br::PixelSamples& b) { b.data = nullptr; },
           [](br::PixelSamples& b) { b.size_bytes -= 2; },
           [](br::PixelSamples& b) { b.type = br::SampleType::UInt8; },  // size no longer fits
           [](br::PixelSamples& b) { b.channels = 2; }, [](br::PixelSamples& b) { b.channels = 5; },
           [](br::PixelSamples& b) { b.width = 0; }, [](br::PixelSamples& b) { b.height = -3; },
           [](br::PixelSamples& b) {
             b.width = 1;
             b.height = 64;
           }}) {
    br::PixelSamples bad = s;
    change(bad);
    EXPECT_THROW(br::normal_image_from_samples(bad, keep), br::InvalidInputError);
  }
  std::vector<float> nan(3 * 4 * 4, 0.5f);
  nan[7] = std::numeric_limits<float>::quiet_NaN();
  br::PixelSamples f;
  f.data = nan.data();
  f.size_bytes = nan.size() * sizeof(float);
  f.width = f.height = 4;
  f.type = br::SampleType::Float32;
  EXPECT_THROW(br::normal_image_from_samples(f, keep), br::InvalidInputError);
}

TEST(Io, TruncatedOrDamagedBytesThrowLibraryErrors) {
  TempDir dir;
  const br::NormalImage image = asymmetric_scene(24);
  std::mt19937 random(7);
  for (const Fixture& f : write_fixtures(dir, image)) {
    const std::vector<std::uint8_t> bytes = file_bytes(dir.file(f.file));
    // Every strict prefix is refused.
    for (std::size_t n = 0; n < bytes.size(); n += (n < 64 ? 1 : 1 + bytes.size() / 61)) {
      const std::string message = error_of([&] { br::decode_normal_image(bytes.data(), n); });
      EXPECT_EQ(message.find("--"), std::string::npos) << message;
      EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    }
    // Damaged bytes either still decode or are refused by a library error; nothing else.
    for (int trial = 0; trial < 60; ++trial) {
      std::vector<std::uint8_t> damaged = bytes;
      const int flips = 1 + trial % 8;
      for (int k = 0; k < flips; ++k)
        damaged[random() % damaged.size()] ^= static_cast<std::uint8_t>(1 + random() % 255);
      try {
        br::decode_normal_image(damaged.data(), damaged.size());
      } catch (const br::Error& e) {
        EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
      } catch (const std::exception& e) {
        ADD_FAILURE() << f.file << ": " << e.what();
      }
    }
  }
  for (const std::string& garbage :
       {std::string("\x89PNG\r\n\x1a\n") + std::string(40, 'x'), std::string("II*\0garbage"),
        std::string("MM\0*\0\0\0\x08\xff\xff"), std::string("\x76\x2f\x31\x01\x02\0\0\0x"),
        std::string("not an image at all")}) {
    const auto* data = reinterpret_cast<const std::uint8_t*>(garbage.data());
    error_of([&] { br::decode_normal_image(data, garbage.size()); });
  }
}

TEST(Io, ExrRoundTripKeepsNormalsToFloatPrecision) {
  TempDir dir;
  const br::NormalImage image = asymmetric_scene(48);
  br::save_normal_image(dir.file("n.exr"), image);
  br::LoadOptions options;
  options.normal_y = br::NormalY::Up;
  const br::NormalImage back = br::load_normal_image(dir.file("n.exr"), options);
  EXPECT_TRUE(back.foreground == image.foreground);
  float worst = 0;
  for (std::size_t i = 0; i < image.normals.size(); ++i)
    if (image.foreground[i])
      worst = std::max(worst, (back.normals[i] - image.normals[i]).cwiseAbs().maxCoeff());
  EXPECT_LT(worst, 4 * std::numeric_limits<float>::epsilon());
  // The stream form writes the same bytes as the file form.
  std::ostringstream stream;
  br::save_normal_image(stream, image, br::ImageFormat::Exr);
  const std::vector<std::uint8_t> file = file_bytes(dir.file("n.exr"));
  EXPECT_TRUE(std::string(file.begin(), file.end()) == stream.str());
}

TEST(Io, SaveNormalImageToAStreamWritesTheFileBytes) {
  TempDir dir;
  const br::NormalImage image = asymmetric_scene(20);
  for (const auto& [name, format, bits] :
       {std::tuple{"a.png", br::ImageFormat::Png, 8}, std::tuple{"b.png", br::ImageFormat::Png, 16},
        std::tuple{"c.tif", br::ImageFormat::Tiff, 16},
        std::tuple{"d.TIFF", br::ImageFormat::Tiff, 8},
        std::tuple{"e.exr", br::ImageFormat::Exr, 16}}) {
    EXPECT_EQ(br::image_format_of(name), format);
    br::save_normal_image(dir.file(name), image, bits);
    std::ostringstream stream;
    br::save_normal_image(stream, image, format, bits);
    const std::vector<std::uint8_t> file = file_bytes(dir.file(name));
    EXPECT_TRUE(std::string(file.begin(), file.end()) == stream.str()) << name;
    // Read back from memory, the stream's bytes are the image.
    const std::string& s = stream.str();
    br::LoadOptions up;
    up.normal_y = br::NormalY::Up;
    const br::NormalImage back =
        br::decode_normal_image(reinterpret_cast<const std::uint8_t*>(s.data()), s.size(), up);
    EXPECT_LT(max_angle_deg(image, back), bits == 8 ? 0.7 : 0.01) << name;
  }
  EXPECT_THROW(br::image_format_of("n.jpg"), br::InvalidInputError);
  std::ostringstream unused;
  try {
    br::save_normal_image(unused, image, br::ImageFormat::Png, 12);
    ADD_FAILURE() << "12 bits accepted";
  } catch (const br::InvalidInputError& e) {
    EXPECT_EQ(e.parameter(), "bits");
  }
  EXPECT_THROW(br::save_normal_image(dir.file("n.png"), image, 12), br::InvalidInputError);
  EXPECT_FALSE(std::filesystem::exists(dir.file("n.png")));
}

TEST(Io, TiffWithItsDirectoryFirstReadsAndTruncatedIsRefusedFromTheHeader) {
  const std::vector<std::uint8_t> tiff = directory_first_tiff();
  br::LoadOptions options;
  options.normal_y = br::NormalY::Up;
  options.background.mode = br::BackgroundMode::None;
  const br::NormalImage image = br::decode_normal_image(tiff.data(), tiff.size(), options);
  ASSERT_EQ(image.width, 4);
  ASSERT_EQ(image.height, 4);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) {
      const Eigen::Vector3f channel(100.0f + 10 * c, 100.0f + 10 * r, 230.0f);
      const Eigen::Vector3f expected =
          (2.0f * channel.array() / 255.0f - 1.0f).matrix().normalized();
      EXPECT_LT((image.normals[image.index(c, r)] - expected).norm(), 1e-6f) << c << ", " << r;
    }
  // Cut inside the strip: the directory reads, the pixels are missing. Refused from the header,
  // before the decoder sees it, as truncated rather than damaged.
  const std::string message =
      error_of([&] { br::decode_normal_image(tiff.data(), tiff.size() - 20); });
  EXPECT_NE(message.find("truncated TIFF"), std::string::npos) << message;
}

// EXR files OpenCV does not write: a data window away from the origin, tiles, half floats, written
// here with OpenEXR itself. Pixel (c, r) holds the raw components (0.1 c - 0.15, 0.1 r - 0.1, 0.9).
TEST(Io, ExrWithOffsetWindowTilesOrHalfFloatsIsRead) {
  TempDir dir;
  const int w = 4, h = 3;
  const Imath::Box2i window({10, 20}, {10 + w - 1, 20 + h - 1});
  std::vector<float> rgb(3 * w * h);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      float* px = &rgb[3 * static_cast<std::size_t>(r * w + c)];
      px[0] = 0.1f * c - 0.15f;
      px[1] = 0.1f * r - 0.1f;
      px[2] = 0.9f;
    }
  for (const auto& [name, tiled, type] :
       {std::tuple{"offset.exr", false, Imf::FLOAT}, std::tuple{"tiled.exr", true, Imf::FLOAT},
        std::tuple{"half.exr", false, Imf::HALF}}) {
    Imf::Header header(window, window);
    if (tiled) header.setTileDescription(Imf::TileDescription(2, 2));
    // OpenEXR writes from a buffer of the file's own type.
    const std::vector<half> halves(rgb.begin(), rgb.end());
    const bool is_half = type == Imf::HALF;
    char* base = is_half ? reinterpret_cast<char*>(const_cast<half*>(halves.data()))
                         : reinterpret_cast<char*>(rgb.data());
    const std::size_t bytes = is_half ? sizeof(half) : sizeof(float);
    Imf::FrameBuffer frame;
    for (int k = 0; k < 3; ++k) {
      const char* channel = k == 0 ? "R" : k == 1 ? "G" : "B";
      header.channels().insert(channel, Imf::Channel(type));
      frame.insert(channel,
                   Imf::Slice::Make(type, base + k * bytes, window, 3 * bytes, 3 * bytes * w));
    }
    if (tiled) {
      Imf::TiledOutputFile file(dir.file(name).c_str(), header);
      file.setFrameBuffer(frame);
      file.writeTiles(0, file.numXTiles() - 1, 0, file.numYTiles() - 1);
    } else {
      Imf::OutputFile file(dir.file(name).c_str(), header);
      file.setFrameBuffer(frame);
      file.writePixels(h);
    }
    br::LoadOptions options;
    options.normal_y = br::NormalY::Up;
    options.background.mode = br::BackgroundMode::None;
    br::LoadReport report;
    const br::NormalImage image = br::load_normal_image(dir.file(name), options, &report);
    ASSERT_EQ(image.width, w) << name;
    ASSERT_EQ(image.height, h) << name;
    EXPECT_EQ(report.bits, 32) << name;
    const float tolerance = type == Imf::HALF ? 2e-3f : 1e-6f;
    for (int r = 0; r < h; ++r)
      for (int c = 0; c < w; ++c) {
        const float* px = &rgb[3 * static_cast<std::size_t>(r * w + c)];
        const Eigen::Vector3f expected = Eigen::Vector3f(px[0], px[1], px[2]).normalized();
        EXPECT_LT((image.normals[image.index(c, r)] - expected).norm(), tolerance)
            << name << " " << c << ", " << r;
      }
  }
}

// ---------------------------------------------------------------------------------------------
// Depth images (issue 11).

namespace {

// A W x H 16-bit heightmap: a flat border of `ground` around a bump whose values are known.
cv::Mat depth_bump(int w, int h, std::uint16_t ground) {
  cv::Mat m(h, w, CV_16UC1, cv::Scalar(ground));
  for (int r = 4; r < h - 4; ++r)
    for (int c = 4; c < w - 4; ++c)
      m.at<std::uint16_t>(r, c) = static_cast<std::uint16_t>(ground + 100 + 37 * r + 11 * c);
  return m;
}

}  // namespace

TEST(DepthIo, SixteenBitPngKeepsItsStepsAndFindsTheBorderConstant) {
  TempDir dir;
  const cv::Mat m = depth_bump(40, 30, 500);
  ASSERT_TRUE(cv::imwrite(dir.file("d.png"), m));
  br::DepthLoadOptions options;
  options.depth_scale = 0.25;  // px per step
  br::DepthLoadReport report;
  const br::DepthImage d = br::load_depth_image(dir.file("d.png"), options, &report);
  ASSERT_EQ(d.width, 40);
  ASSERT_EQ(d.height, 30);
  EXPECT_EQ(report.channels, 1);
  EXPECT_EQ(report.bits, 16);
  EXPECT_EQ(report.background_from, "rule");
  EXPECT_EQ(report.ground, 500);
  EXPECT_EQ(report.depth_scale, 0.25);
  EXPECT_EQ(report.foreground_pixels, 32u * 22u);
  for (int r = 0; r < 30; ++r)
    for (int c = 0; c < 40; ++c) {
      const std::size_t i = d.index(c, r);
      const bool inside = r >= 4 && r < 26 && c >= 4 && c < 36;
      EXPECT_EQ(d.foreground[i], inside ? 1 : 0) << c << ", " << r;
      // Heights are the steps above the ground times the scale, exactly.
      EXPECT_EQ(d.heights[i], inside ? 0.25f * (m.at<std::uint16_t>(r, c) - 500) : 0.0f);
    }
  // The same from bytes and from samples.
  const std::vector<std::uint8_t> bytes = file_bytes(dir.file("d.png"));
  const br::DepthImage from_bytes = br::decode_depth_image(bytes.data(), bytes.size(), options);
  EXPECT_TRUE(from_bytes.heights == d.heights && from_bytes.foreground == d.foreground);
  br::PixelSamples s;
  s.data = m.data;
  s.size_bytes = m.total() * m.elemSize();
  s.width = m.cols;
  s.height = m.rows;
  s.channels = 1;
  s.type = br::SampleType::UInt16;
  const br::DepthImage from_samples = br::depth_image_from_samples(s, options);
  EXPECT_TRUE(from_samples.heights == d.heights && from_samples.foreground == d.foreground);
}

TEST(DepthIo, AutomaticScaleMakesTheIntegerRangeHalfTheLongerSide) {
  TempDir dir;
  cv::Mat m8(20, 64, CV_8UC1, cv::Scalar(0));
  m8(cv::Rect(10, 5, 20, 10)).setTo(255);
  ASSERT_TRUE(cv::imwrite(dir.file("d8.png"), m8));
  br::DepthLoadReport report;
  const br::DepthImage d8 = br::load_depth_image(dir.file("d8.png"), {}, &report);
  EXPECT_DOUBLE_EQ(report.depth_scale, 32.0 / 255.0);
  EXPECT_FLOAT_EQ(d8.heights[d8.index(15, 8)], 32.0f);
  const cv::Mat m16 = depth_bump(64, 20, 0);
  ASSERT_TRUE(cv::imwrite(dir.file("d16.tif"), m16));
  const br::DepthImage d16 = br::load_depth_image(dir.file("d16.tif"), {}, &report);
  EXPECT_EQ(report.bits, 16);
  EXPECT_DOUBLE_EQ(report.depth_scale, 32.0 / 65535.0);
  EXPECT_FLOAT_EQ(d16.heights[d16.index(10, 10)],
                  static_cast<float>(m16.at<std::uint16_t>(10, 10) * 32.0 / 65535.0));
}

TEST(DepthIo, FloatTiffAndExrAreReadAsPixelsWithNanBackground) {
  TempDir dir;
  const int w = 16, h = 12;
  cv::Mat f(h, w, CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  for (int r = 3; r < 9; ++r)
    for (int c = 2; c < 13; ++c) f.at<float>(r, c) = 7.5f + 0.25f * c - 0.5f * r;
  ASSERT_TRUE(cv::imwrite(dir.file("d.tif"), f));
  std::vector<float> values(f.begin<float>(), f.end<float>());
  std::vector<std::uint8_t> mask(values.size());
  for (std::size_t i = 0; i < values.size(); ++i) mask[i] = !std::isnan(values[i]);
  br::write_depth_image(dir.file("d.exr"), w, h, values, mask);
  float lowest = INFINITY;
  for (float v : values)
    if (!std::isnan(v)) lowest = std::min(lowest, v);
  for (const char* name : {"d.tif", "d.exr"}) {
    br::DepthLoadReport report;
    const br::DepthImage d = br::load_depth_image(dir.file(name), {}, &report);
    EXPECT_EQ(report.bits, 32) << name;
    EXPECT_EQ(report.background_from, "nan") << name;
    EXPECT_EQ(report.depth_scale, 1.0) << name;
    EXPECT_EQ(report.nan_pixels, static_cast<std::size_t>(w * h - 6 * 11)) << name;
    EXPECT_TRUE(d.foreground == mask) << name;
    // Measured from the object's farthest point.
    for (std::size_t i = 0; i < values.size(); ++i)
      EXPECT_EQ(d.heights[i], mask[i] ? values[i] - lowest : 0.0f) << name << " " << i;
  }
}

// A renderer's depth pass: an OpenEXR file with a Z channel alone, a distance from the camera
// (larger = farther), the background far away (1e10, as Blender writes it). Read as a depth, the
// nearest point is the highest; --invert reads the values as they are.
TEST(DepthIo, AZOnlyExrIsADistanceImage) {
  TempDir dir;
  const int w = 16, h = 12;
  std::vector<float> z(static_cast<std::size_t>(w) * h, 1e10f);
  for (int r = 3; r < 9; ++r)
    for (int c = 2; c < 13; ++c) z[static_cast<std::size_t>(r) * w + c] = 40.0f + 0.5f * c;
  const Imath::Box2i window(Imath::V2i(0, 0), Imath::V2i(w - 1, h - 1));
  Imf::Header header(window, window);
  header.channels().insert("Z", Imf::Channel(Imf::FLOAT));
  Imf::FrameBuffer frame;
  frame.insert("Z",
               Imf::Slice::Make(Imf::FLOAT, z.data(), window, sizeof(float), sizeof(float) * w));
  {
    Imf::OutputFile file(dir.file("z.exr").c_str(), header);
    file.setFrameBuffer(frame);
    file.writePixels(h);
  }
  EXPECT_EQ(br::image_kind(dir.file("z.exr")), br::ImageKind::Depth);
  br::DepthLoadReport report;
  const br::DepthImage d = br::load_depth_image(dir.file("z.exr"), {}, &report);
  EXPECT_TRUE(report.distance_channel);
  EXPECT_EQ(report.background_pixels, static_cast<std::size_t>(w * h - 6 * 11));
  // Column 2 is the nearest (40), column 12 the farthest (45): heights 5 down to 0.
  EXPECT_FLOAT_EQ(d.heights[3 * w + 2], 5.0f);
  EXPECT_FLOAT_EQ(d.heights[3 * w + 12], 0.0f);
  EXPECT_EQ(d.heights[0], 0.0f);
  br::DepthLoadOptions as_is;
  as_is.invert = true;
  const br::DepthImage e = br::load_depth_image(dir.file("z.exr"), as_is);
  EXPECT_FLOAT_EQ(e.heights[3 * w + 2], 0.0f);
  EXPECT_FLOAT_EQ(e.heights[3 * w + 12], 5.0f);
}

TEST(DepthIo, RenderedDepthPngAndExrReadBackAsTheRender) {
  TempDir dir;
  br::RenderOptions view;
  view.size = 48;
  const br::RenderedModel rendered = br::render_model(br::uv_sphere(24, 12), view);
  const br::DepthImage truth = br::depth_image_of(rendered);
  br::write_depth_image(dir.file("d.png"), truth.width, truth.height, truth.heights,
                        truth.foreground);
  br::write_depth_image(dir.file("d.exr"), truth.width, truth.height, truth.heights,
                        truth.foreground);
  float low = INFINITY, top = -INFINITY;
  for (std::size_t i = 0; i < truth.heights.size(); ++i)
    if (truth.foreground[i]) {
      low = std::min(low, truth.heights[i]);
      top = std::max(top, truth.heights[i]);
    }
  // The PNG: background 0 apart from the farthest point (1), so the mask comes back exactly;
  // with the scale that maps its 65534 steps to the depth range, so do the heights.
  br::DepthLoadOptions png_options;
  png_options.depth_scale = (top - low) / 65534.0;
  br::DepthLoadReport report;
  const br::DepthImage png = br::load_depth_image(dir.file("d.png"), png_options, &report);
  EXPECT_EQ(report.background_from, "rule");
  EXPECT_TRUE(png.foreground == truth.foreground);
  const br::DepthImage exr = br::load_depth_image(dir.file("d.exr"), {}, &report);
  EXPECT_EQ(report.background_from, "nan");
  EXPECT_TRUE(exr.foreground == truth.foreground);
  double worst_png = 0, worst_exr = 0;
  for (std::size_t i = 0; i < truth.heights.size(); ++i) {
    if (!truth.foreground[i]) continue;
    worst_png = std::max(worst_png, std::abs(double{png.heights[i]} - (truth.heights[i] - low)));
    worst_exr = std::max(worst_exr, std::abs(double{exr.heights[i]} - (truth.heights[i] - low)));
  }
  EXPECT_LT(worst_png, 1.0 * png_options.depth_scale + 1e-4 * top);  // one step (and rounding)
  EXPECT_LT(worst_exr, 1e-5 * top);
  EXPECT_GT(top - low, 10.0f);  // a sphere 43 px across is about 21 px deep: heights in pixels
}

TEST(DepthIo, AlphaMaskInvertAndGreyColourImages) {
  TempDir dir;
  // Grey + alpha: the helper writes grey 0x80, alpha 0xff everywhere: opaque alpha says nothing,
  // and by the rule the constant image is all background.
  write_grey_alpha_png(dir.file("ga.png"), 8, 8);
  br::DepthLoadReport report;
  EXPECT_THROW(br::load_depth_image(dir.file("ga.png"), {}, &report), br::InvalidInputError);
  EXPECT_EQ(report.channels, 2);
  EXPECT_EQ(report.background_from, "rule");
  EXPECT_EQ(br::image_kind(dir.file("ga.png")), br::ImageKind::Depth);

  // BGRA with a transparent border: alpha is the background.
  cv::Mat bgra(10, 12, CV_8UC4, cv::Scalar(90, 90, 90, 0));
  bgra(cv::Rect(3, 2, 5, 6)).setTo(cv::Scalar(140, 140, 140, 255));
  ASSERT_TRUE(cv::imwrite(dir.file("grey-rgba.png"), bgra));
  br::DepthLoadOptions scaled;
  scaled.depth_scale = 2;
  const br::DepthImage alpha = br::load_depth_image(dir.file("grey-rgba.png"), scaled, &report);
  EXPECT_EQ(report.background_from, "alpha");
  EXPECT_EQ(report.foreground_pixels, 30u);
  EXPECT_EQ(alpha.heights[alpha.index(4, 4)], 0.0f);  // ground = the object's lowest value
  EXPECT_EQ(br::image_kind(dir.file("grey-rgba.png")), br::ImageKind::Depth);

  // A distance image: the object is darker (nearer) than its white border. Without invert it
  // lies below its background, which is said; with invert it rises from it.
  cv::Mat far(10, 10, CV_8UC1, cv::Scalar(255));
  far(cv::Rect(2, 2, 6, 6)).setTo(100);
  far.at<std::uint8_t>(4, 4) = 50;
  ASSERT_TRUE(cv::imwrite(dir.file("far.png"), far));
  const br::DepthImage below = br::load_depth_image(dir.file("far.png"), scaled, &report);
  ASSERT_EQ(report.warnings.size(), 1u);
  EXPECT_NE(report.warnings[0].find("inverted"), std::string::npos);
  EXPECT_EQ(below.heights[below.index(3, 3)], -310.0f);
  scaled.invert = true;
  const br::DepthImage inverted = br::load_depth_image(dir.file("far.png"), scaled, &report);
  EXPECT_TRUE(report.warnings.empty());
  EXPECT_EQ(report.ground, -255);
  EXPECT_EQ(inverted.heights[inverted.index(3, 3)], 310.0f);
  EXPECT_EQ(inverted.heights[inverted.index(4, 4)], 410.0f);
  EXPECT_EQ(inverted.heights[inverted.index(0, 0)], 0.0f);

  // A mask file overrides the rule.
  cv::Mat mask(10, 10, CV_8UC1, cv::Scalar(0));
  mask(cv::Rect(4, 4, 2, 2)).setTo(255);
  ASSERT_TRUE(cv::imwrite(dir.file("mask.png"), mask));
  br::DepthLoadOptions masked;
  masked.mask_path = dir.file("mask.png");
  br::load_depth_image(dir.file("far.png"), masked, &report);
  EXPECT_EQ(report.background_from, "mask");
  EXPECT_EQ(report.foreground_pixels, 4u);
}

TEST(DepthIo, ImageKindTellsNormalsFromDepth) {
  TempDir dir;
  const br::NormalImage normals = br::render_analytic_normals(br::gaussian_bump(), 16, 16);
  br::save_normal_image(dir.file("n.png"), normals);
  EXPECT_EQ(br::image_kind(dir.file("n.png")), br::ImageKind::Normals);
  br::save_normal_image(dir.file("n.exr"), normals);
  EXPECT_EQ(br::image_kind(dir.file("n.exr")), br::ImageKind::Normals);
  ASSERT_TRUE(cv::imwrite(dir.file("g.png"), depth_bump(16, 16, 0)));
  EXPECT_EQ(br::image_kind(dir.file("g.png")), br::ImageKind::Depth);
  ASSERT_TRUE(cv::imwrite(dir.file("g.tif"), depth_bump(16, 16, 0)));
  EXPECT_EQ(br::image_kind(dir.file("g.tif")), br::ImageKind::Depth);
  cv::Mat grey_rgb;
  cv::cvtColor(depth_bump(16, 16, 0), grey_rgb, cv::COLOR_GRAY2BGR);
  ASSERT_TRUE(cv::imwrite(dir.file("grey-rgb.png"), grey_rgb));
  EXPECT_EQ(br::image_kind(dir.file("grey-rgb.png")), br::ImageKind::Depth);
  // A grey picture saved as colour reads as depth; a colour one does not.
  EXPECT_NO_THROW(br::load_depth_image(dir.file("grey-rgb.png")));
  EXPECT_THROW(br::load_depth_image(dir.file("n.png")), br::InvalidInputError);
}

// ImageFile decodes once and reads as the loaders do: the same kind as image_kind, the same
// images and reports as load_normal_image and load_depth_image, and their errors.
TEST(DepthIo, AnImageFileReadsAsTheLoadersDo) {
  TempDir dir;
  const br::NormalImage normals = br::render_analytic_normals(br::gaussian_bump(), 16, 16);
  br::save_normal_image(dir.file("n.png"), normals);
  br::save_normal_image(dir.file("n.exr"), normals);
  ASSERT_TRUE(cv::imwrite(dir.file("g.png"), depth_bump(16, 16, 0)));
  ASSERT_TRUE(cv::imwrite(dir.file("g.tif"), depth_bump(16, 16, 0)));
  cv::Mat grey_rgb;
  cv::cvtColor(depth_bump(16, 16, 0), grey_rgb, cv::COLOR_GRAY2BGR);
  ASSERT_TRUE(cv::imwrite(dir.file("grey-rgb.png"), grey_rgb));
  for (const char* name : {"n.png", "n.exr", "g.png", "g.tif", "grey-rgb.png"}) {
    const std::string path = dir.file(name);
    const br::ImageFile file(path);
    EXPECT_EQ(file.kind(), br::image_kind(path)) << name;
    if (file.kind() == br::ImageKind::Normals) {
      br::LoadReport once, twice;
      const br::NormalImage a = file.normal_image({}, &once),
                            b = br::load_normal_image(path, {}, &twice);
      EXPECT_EQ(a.width, b.width) << name;
      EXPECT_TRUE(a.normals == b.normals && a.foreground == b.foreground) << name;
      EXPECT_EQ(once.background_decision, twice.background_decision) << name;
      EXPECT_EQ(once.normal_y_decision, twice.normal_y_decision) << name;
      EXPECT_THROW((void)file.depth_image(), br::InvalidInputError) << name;  // colour
    } else {
      br::DepthLoadOptions inverted;
      inverted.invert = true;
      br::DepthLoadReport once, twice;
      const br::DepthImage a = file.depth_image(inverted, &once),
                           b = br::load_depth_image(path, inverted, &twice);
      EXPECT_TRUE(a.heights == b.heights && a.foreground == b.foreground) << name;
      EXPECT_EQ(once.background_decision, twice.background_decision) << name;
      EXPECT_EQ(once.bits, twice.bits) << name;
    }
  }
  // The loaders' refusals: a grey PNG as normals, and the pixel limit of each read.
  EXPECT_THROW((void)br::ImageFile(dir.file("g.png")).normal_image(), br::InvalidInputError);
  br::LoadOptions small;
  small.max_pixels = 100;
  EXPECT_THROW((void)br::ImageFile(dir.file("n.png")).normal_image(small), br::InvalidInputError);
  EXPECT_THROW(br::ImageFile(dir.file("n.png"), 100), br::InvalidInputError);
  EXPECT_THROW(br::ImageFile(dir.file("missing.png")), br::IOError);
}

TEST(DepthIo, BadDepthInputsThrowClearErrors) {
  TempDir dir;
  EXPECT_THROW(br::load_depth_image(dir.file("missing.png")), br::IOError);
  write_bytes(dir.file("text.png"), "not an image");
  EXPECT_THROW(br::load_depth_image(dir.file("text.png")), br::IOError);
  ASSERT_TRUE(cv::imwrite(dir.file("d.png"), depth_bump(20, 20, 0)));
  const std::vector<std::uint8_t> bytes = file_bytes(dir.file("d.png"));
  EXPECT_THROW(br::decode_depth_image(bytes.data(), bytes.size() / 2), br::IOError);
  EXPECT_THROW(br::decode_depth_image(nullptr, 0), br::IOError);
  // Constant: the whole border is the background and the flood fill takes everything.
  ASSERT_TRUE(cv::imwrite(dir.file("flat.png"), cv::Mat(8, 8, CV_16UC1, cv::Scalar(9))));
  EXPECT_THROW(br::load_depth_image(dir.file("flat.png")), br::InvalidInputError);
  ASSERT_TRUE(cv::imwrite(dir.file("tiny.png"), cv::Mat(1, 8, CV_16UC1, cv::Scalar(9))));
  EXPECT_THROW(br::load_depth_image(dir.file("tiny.png")), br::InvalidInputError);
  cv::Mat inf(8, 8, CV_32FC1, cv::Scalar(1));
  inf.at<float>(3, 3) = std::numeric_limits<float>::infinity();
  ASSERT_TRUE(cv::imwrite(dir.file("inf.tif"), inf));
  EXPECT_THROW(br::load_depth_image(dir.file("inf.tif")), br::InvalidInputError);
  for (double scale : {-1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    br::DepthLoadOptions o;
    o.depth_scale = scale;
    try {
      br::load_depth_image(dir.file("d.png"), o);
      ADD_FAILURE() << scale << " accepted";
    } catch (const br::InvalidInputError& e) {
      EXPECT_EQ(e.parameter(), "depth_scale");
    }
  }
  br::DepthLoadOptions huge_scale;
  huge_scale.depth_scale = 1e29;  // finite, but the heights overflow a float
  EXPECT_THROW(br::load_depth_image(dir.file("d.png"), huge_scale), br::InvalidInputError);
  // Sizes from the header, before decoding.
  for (const auto& bytes_of : {png_header_only(20000, 20000), tiff_header_only(20000, 20000),
                               exr_header_only(20000, 20000)}) {
    try {
      br::decode_depth_image(bytes_of.data(), bytes_of.size());
      ADD_FAILURE() << "accepted";
    } catch (const br::InvalidInputError& e) {
      EXPECT_EQ(e.parameter(), "max_pixels");
    }
  }
  // Samples: null, wrong size, channels.
  std::vector<float> grey(64, 1.0f);
  br::PixelSamples s;
  s.data = grey.data();
  s.size_bytes = grey.size() * sizeof(float);
  s.width = s.height = 8;
  s.channels = 1;
  s.type = br::SampleType::Float32;
  s.size_bytes -= 1;
  EXPECT_THROW(br::depth_image_from_samples(s), br::InvalidInputError);
  s.size_bytes += 1;
  s.channels = 5;
  EXPECT_THROW(br::depth_image_from_samples(s), br::InvalidInputError);
  s.channels = 1;
  s.data = nullptr;
  EXPECT_THROW(br::depth_image_from_samples(s), br::InvalidInputError);
  br::DepthLoadOptions twice;
  twice.mask_path = "a.png";
  twice.mask_pixels.assign(64, 1);
  s.data = grey.data();
  EXPECT_THROW(br::depth_image_from_samples(s, twice), br::InvalidInputError);
}
