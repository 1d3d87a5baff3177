// Writes the fuzzers' seed corpora from small generated inputs (no external data):
//   make_fuzz_seeds DIR  ->  DIR/model, DIR/mesh_roundtrip, DIR/normal_image, DIR/depth_image,
//                            DIR/studio_request
// Model seeds start with the harness's format byte (0 ply, 1 stl, 2 off, 3 obj, 4 glb, 5 gltf).
#include <tiffio.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "basrelief/export.h"
#include "basrelief/io.h"
#include "basrelief/render.h"

namespace br = basrelief;
namespace fs = std::filesystem;

namespace {

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void put(const fs::path& p, const std::string& bytes) {
  std::ofstream(p, std::ios::binary) << bytes;
}

br::ReliefMesh pyramid() {
  br::ReliefMesh m;
  m.vertices.resize(5, 3);
  m.vertices << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0.5, 0.5, 0.8;
  m.triangles.resize(6, 3);
  m.triangles << 0, 1, 4, 1, 2, 4, 2, 3, 4, 3, 0, 4, 0, 2, 1, 0, 3, 2;
  return m;
}

std::string ascii_ply(const br::ReliefMesh& m) {
  std::ostringstream s;
  s << "ply\nformat ascii 1.0\nelement vertex " << m.vertices.rows()
    << "\nproperty float x\nproperty float y\nproperty float z\nelement face " << m.triangles.rows()
    << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (Eigen::Index v = 0; v < m.vertices.rows(); ++v)
    s << m.vertices(v, 0) << ' ' << m.vertices(v, 1) << ' ' << m.vertices(v, 2) << '\n';
  s << "4 0 1 2 3\n";  // a quad, then the sides
  for (Eigen::Index f = 0; f < 4; ++f)
    s << "3 " << m.triangles(f, 0) << ' ' << m.triangles(f, 1) << ' ' << m.triangles(f, 2) << '\n';
  return s.str();
}

std::string ascii_stl(const br::ReliefMesh& m) {
  std::ostringstream s;
  s << "solid seed\n";
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f) {
    s << "facet normal 0 0 1\n outer loop\n";
    for (int k = 0; k < 3; ++k)
      s << "  vertex " << m.vertices(m.triangles(f, k), 0) << ' '
        << m.vertices(m.triangles(f, k), 1) << ' ' << m.vertices(m.triangles(f, k), 2) << '\n';
    s << " endloop\nendfacet\n";
  }
  s << "endsolid seed\n";
  return s.str();
}

std::string off(const br::ReliefMesh& m) {
  std::ostringstream s;
  s << "OFF\n" << m.vertices.rows() << ' ' << m.triangles.rows() << " 0\n";
  for (Eigen::Index v = 0; v < m.vertices.rows(); ++v)
    s << m.vertices(v, 0) << ' ' << m.vertices(v, 1) << ' ' << m.vertices(v, 2) << '\n';
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f)
    s << "3 " << m.triangles(f, 0) << ' ' << m.triangles(f, 1) << ' ' << m.triangles(f, 2) << '\n';
  return s.str();
}

// One triangle as glTF 2.0 with an embedded (base64) buffer: 3 float3 positions, 3 uint16.
std::string gltf_triangle() {
  return R"({"asset":{"version":"2.0"},"scenes":[{"nodes":[0]}],"scene":0,"nodes":[{"mesh":0}],)"
         R"("meshes":[{"primitives":[{"attributes":{"POSITION":1},"indices":0}]}],)"
         R"("buffers":[{"byteLength":44,"uri":"data:application/octet-stream;base64,)"
         R"(AAABAAIAAAAAAAAAAAAAAAAAAAAAAIA/AAAAAAAAAAAAAAAAAACAPwAAAAA="}],)"
         R"("bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":6,"target":34963},)"
         R"({"buffer":0,"byteOffset":8,"byteLength":36,"target":34962}],)"
         R"("accessors":[{"bufferView":0,"byteOffset":0,"componentType":5123,"count":3,"type":"SCALAR",)"
         R"("max":[2],"min":[0]},{"bufferView":1,"byteOffset":0,"componentType":5126,"count":3,)"
         R"("type":"VEC3","max":[1,1,0],"min":[0,0,0]}]})";
}

// The image as TIFF in layouts basrelief's encoder does not write, for the fuzzer to start from:
// 16 x 16 tiles, one plane a channel, Deflate, big-endian ("wb"), 16-bit RGB.
void write_libtiff_variant(const fs::path& path, const br::NormalImage& image) {
  TIFF* tif = TIFFOpen(path.c_str(), "wb");
  if (!tif) return;
  const std::uint32_t w = static_cast<std::uint32_t>(image.width), t = 16;
  const std::uint32_t h = static_cast<std::uint32_t>(image.height);
  TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, w);
  TIFFSetField(tif, TIFFTAG_IMAGELENGTH, h);
  TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, 3);
  TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, 16);
  TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_RGB);
  TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_SEPARATE);
  TIFFSetField(tif, TIFFTAG_COMPRESSION, COMPRESSION_ADOBE_DEFLATE);
  TIFFSetField(tif, TIFFTAG_TILEWIDTH, t);
  TIFFSetField(tif, TIFFTAG_TILELENGTH, t);
  std::vector<std::uint16_t> tile(t * t);
  for (std::uint16_t k = 0; k < 3; ++k)
    for (std::uint32_t y = 0; y < h; y += t)
      for (std::uint32_t x = 0; x < w; x += t) {
        for (std::uint32_t r = 0; r < t; ++r)
          for (std::uint32_t c = 0; c < t; ++c) {
            const int col = static_cast<int>(std::min(x + c, w - 1));
            const int row = static_cast<int>(std::min(y + r, h - 1));
            tile[r * t + c] = static_cast<std::uint16_t>(
                32767.5f * (image.normals[image.index(col, row)][k] + 1.0f));
          }
        TIFFWriteTile(tif, tile.data(), x, y, 0, k);
      }
  TIFFClose(tif);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_fuzz_seeds DIR\n");
    return 2;
  }
  const fs::path root = argv[1];
  for (const char* d : {"model", "mesh_roundtrip", "normal_image", "depth_image", "studio_request"})
    fs::create_directories(root / d);
  const fs::path tmp = root / "tmp";
  fs::create_directories(tmp);

  // Models.
  const br::ReliefMesh m = pyramid();
  br::write_mesh((tmp / "m.ply").string(), m);
  br::write_mesh((tmp / "m.stl").string(), m);
  br::write_mesh((tmp / "m.obj").string(), m);
  const std::pair<char, std::string> models[] = {
      {0, slurp(tmp / "m.ply")},
      {0, ascii_ply(m)},
      {1, slurp(tmp / "m.stl")},
      {1, ascii_stl(m)},
      {2, off(m)},
      {3, slurp(tmp / "m.obj")},
      {3, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1 4//1\nf -1 -2 -3\n"},
      {5, gltf_triangle()},
      {6, slurp(tmp / "m.ply")}};  // 6: the same, rendered at angles
  int n = 0;
  for (const auto& [format, bytes] : models)
    put(root / "model" / ("seed" + std::to_string(n++)), std::string(1, format) + bytes);

  // Mesh round trip: a few byte strings (the harness reads any bytes).
  put(root / "mesh_roundtrip" / "zeros", std::string(64, '\0'));
  put(root / "mesh_roundtrip" / "ramp", [] {
    std::string s;
    for (int i = 0; i < 256; ++i) s.push_back(static_cast<char>(i));
    return s;
  }());
  put(root / "mesh_roundtrip" / "text", "a mesh of a few vertices and triangles, any bytes at all");

  // Normal images: a small analytic scene in each format, with and without a mask.
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 24, 20);
  br::save_normal_image((tmp / "n8.png").string(), image, 8);
  br::save_normal_image((tmp / "n16.png").string(), image, 16);
  br::save_normal_image((tmp / "n.exr").string(), image);
  br::save_normal_image((tmp / "n8.tif").string(), image, 8);
  br::save_normal_image((tmp / "n16.tif").string(), image, 16);
  write_libtiff_variant(tmp / "tiled.tif", image);
  cv::Mat bgr(image.height, image.width, CV_8UC3), mask(image.height, image.width, CV_8UC1);
  for (int r = 0; r < image.height; ++r)
    for (int c = 0; c < image.width; ++c) {
      const Eigen::Vector3f& v = image.normals[image.index(c, r)];
      bgr.at<cv::Vec3b>(r, c) = cv::Vec3b(static_cast<uchar>(127.5f * (v.z() + 1)),
                                          static_cast<uchar>(127.5f * (v.y() + 1)),
                                          static_cast<uchar>(127.5f * (v.x() + 1)));
      mask.at<uchar>(r, c) = image.foreground[image.index(c, r)] ? 255 : 0;
    }
  cv::imwrite((tmp / "n.tif").string(), bgr);
  cv::imwrite((tmp / "mask.png").string(), mask);
  const std::string mask_bytes = slurp(tmp / "mask.png");
  // First byte: y convention, mask; second: mesh mode, cutout, solid.
  auto head = [](int format, int mode) {
    return std::string{static_cast<char>(format), static_cast<char>(mode)};
  };
  auto with_mask = [&](int format, int mode, const std::string& img) {
    std::string s = head(format | 0x20, mode);
    s.push_back(static_cast<char>(mask_bytes.size() & 0xff));
    s.push_back(static_cast<char>(mask_bytes.size() >> 8));
    return s + mask_bytes + img;
  };
  const std::pair<std::string, std::string> images[] = {
      {"png8-adaptive", head(0, 0) + slurp(tmp / "n8.png")},
      {"png16-full-solid", head(0, 1 | 8) + slurp(tmp / "n16.png")},
      {"tif-error", head(1, 2) + slurp(tmp / "n.tif")},
      {"exr-adaptive-cutout", head(2, 4) + slurp(tmp / "n.exr")},
      {"png16-mask-full-cutout-solid", with_mask(0, 1 | 4 | 8, slurp(tmp / "n16.png"))},
      {"tif-mask-down-adaptive-solid", with_mask(1 | 4, 8, slurp(tmp / "n.tif"))},
      {"tif8-full", head(0, 1) + slurp(tmp / "n8.tif")},
      {"tif16-adaptive", head(0, 0) + slurp(tmp / "n16.tif")},
      {"tif-tiled-planes-full", head(0, 1) + slurp(tmp / "tiled.tif")}};
  for (const auto& [name, bytes] : images) put(root / "normal_image" / name, bytes);

  // Depth images: the scene's heights as 8/16-bit PNG and TIFF, float TIFF with NaN background,
  // the render's EXR, grey + alpha; first byte: invert, scale, mask; second: method, mesh, ...
  const std::vector<double> z = br::analytic_heights(br::medallion_scene(), 24, 20);
  double top = 0;
  for (double v : z) top = std::max(top, v);
  cv::Mat d8(20, 24, CV_8UC1), d16(20, 24, CV_16UC1), df(20, 24, CV_32FC1), dga(20, 24, CV_8UC4);
  std::vector<float> depth(z.size());
  for (int r = 0; r < 20; ++r)
    for (int c = 0; c < 24; ++c) {
      const std::size_t i = static_cast<std::size_t>(r) * 24 + c;
      const double t = top > 0 ? z[i] / top : 0;
      d8.at<uchar>(r, c) = static_cast<uchar>(255 * t);
      d16.at<std::uint16_t>(r, c) = static_cast<std::uint16_t>(65535 * t);
      df.at<float>(r, c) = image.foreground[i] ? static_cast<float>(z[i]) : NAN;
      const uchar g = static_cast<uchar>(255 * t);
      dga.at<cv::Vec4b>(r, c) = cv::Vec4b(g, g, g, image.foreground[i] ? 255 : 0);
      depth[i] = static_cast<float>(z[i]);
    }
  cv::imwrite((tmp / "d8.png").string(), d8);
  cv::imwrite((tmp / "d16.png").string(), d16);
  cv::imwrite((tmp / "d16.tif").string(), d16);
  cv::imwrite((tmp / "df.tif").string(), df);
  cv::imwrite((tmp / "dga.png").string(), dga);
  br::write_depth_image((tmp / "d.exr").string(), 24, 20, depth, image.foreground);
  br::write_depth_image((tmp / "d.png").string(), 24, 20, depth, image.foreground);
  const std::pair<std::string, std::string> depths[] = {
      {"png8-direct-full", head(0, 1) + slurp(tmp / "d8.png")},
      {"png16-weyrich-error-solid", head(2, 2 | 4 | 16) + slurp(tmp / "d16.png")},
      {"tif16-sun-full-cutout", head(4, 3 | 8) + slurp(tmp / "d16.tif")},
      {"tif-float-paper-adaptive", head(0, 0 | 0x40) + slurp(tmp / "df.tif")},
      {"exr-weyrich-filters", head(0, 2 | 32) + slurp(tmp / "d.exr")},
      {"png-render-invert-sun", head(1, 3 | 4) + slurp(tmp / "d.png")},
      {"grey-alpha-direct-solid", head(0, 1 | 16) + slurp(tmp / "dga.png")},
      {"png16-mask-direct-error", with_mask(0, 1 | 4, slurp(tmp / "d16.png"))}};
  for (const auto& [name, bytes] : depths) put(root / "depth_image" / name, bytes);
  // The studio's bodies, as its page sends them: a byte for the reader (0 parameters, 1 a
  // stroke), then the JSON.
  const std::pair<std::string, std::string> requests[] = {
      {"params-adaptive", std::string(1, '\0') +
                              R"({"mesh":"adaptive","k":"5/9","beta":0.1,"delta":15,)"
                              R"("max_slope":5,"energy":"gradient","triangles":0,"width_mm":100,)"
                              R"("height_mm":4,"solid":true,"base":2,"compare_full":false})"},
      {"params-error", std::string(1, '\0') + R"({"mesh":"error","triangles":5000})"},
      {"stroke-raise", std::string(1, '\1') + R"({"brush":"raise","radius":8,"strength":0.4,)"
                                              R"("points":[[10,12],[20,24],[30,20]]})"},
      {"stroke-restore",
       std::string(1, '\1') + R"({"brush":"restore","radius":5,"points":[[24,24]]})"},
      {"stroke-smooth",
       std::string(1, '\1') + R"({"brush":"smooth","radius":30,"strength":1,"points":[[0,0]]})"}};
  for (const auto& [name, bytes] : requests) put(root / "studio_request" / name, bytes);
  fs::remove_all(tmp);
  return 0;
}
