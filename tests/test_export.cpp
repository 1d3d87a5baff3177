// Solids, writers, heightmaps and units.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <sstream>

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

std::string file_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

cv::Mat decode_png(const std::string& bytes) {
  const std::vector<uchar> buf(bytes.begin(), bytes.end());
  return cv::imdecode(buf, cv::IMREAD_UNCHANGED);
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

namespace {

// One member of a zip file, read by Info-ZIP's unzip (independent of the libraries that wrote
// it; minizip 1.1 refuses the zip64 local headers libzip writes, which unzip, Python's zipfile
// and slicers read).
std::string unzip_member(const std::string& zip, const std::string& name) {
  std::string bytes;
  FILE* pipe = ::popen(("unzip -p '" + zip + "' '" + name + "' 2>/dev/null").c_str(), "r");
  if (!pipe) return bytes;
  char buffer[65536];
  std::size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0) bytes.append(buffer, n);
  ::pclose(pipe);
  return bytes;
}

// The values of attribute `name` of every element `tag` in XML text, in order.
std::vector<double> attribute_values(const std::string& xml, const std::string& tag,
                                     const std::string& name) {
  std::vector<double> values;
  for (std::size_t at = xml.find("<" + tag + " "); at != std::string::npos;
       at = xml.find("<" + tag + " ", at + 1)) {
    const std::size_t end = xml.find('>', at);
    const std::size_t a = xml.find(" " + name + "=\"", at);
    if (a == std::string::npos || a > end) continue;
    // strtod in place: a substr copied the rest of the file for each value (quadratic).
    values.push_back(std::strtod(xml.c_str() + a + name.size() + 3, nullptr));
  }
  return values;
}

}  // namespace

TEST(Export, ThreeMfHoldsTheMeshInMillimetres) {
  TempDir dir;
  const br::ReliefMesh relief = br::make_solid(cap_relief(24, false), 1.5);
  const std::string path = dir.file("m.3mf");
  const std::size_t bytes = br::write_mesh(path, relief);
  EXPECT_EQ(bytes, std::filesystem::file_size(path));
  // The package: content types, the relationship to the model, the model.
  EXPECT_NE(unzip_member(path, "\\[Content_Types\\].xml")  // unzip reads [ ] as a pattern
                .find("application/vnd.ms-package.3dmanufacturing-3dmodel+xml"),
            std::string::npos);
  EXPECT_NE(unzip_member(path, "_rels/.rels").find("/3D/3dmodel.model"), std::string::npos);
  const std::string model = unzip_member(path, "3D/3dmodel.model");
  ASSERT_FALSE(model.empty());
  EXPECT_NE(model.find("unit=\"millimeter\""), std::string::npos);
  EXPECT_NE(model.find("<item objectid=\"1\""), std::string::npos);  // one build item
  const std::vector<double> x = attribute_values(model, "vertex", "x"),
                            y = attribute_values(model, "vertex", "y"),
                            z = attribute_values(model, "vertex", "z");
  const std::vector<double> v1 = attribute_values(model, "triangle", "v1"),
                            v2 = attribute_values(model, "triangle", "v2"),
                            v3 = attribute_values(model, "triangle", "v3");
  ASSERT_EQ(x.size(), static_cast<std::size_t>(relief.vertices.rows()));
  ASSERT_EQ(v1.size(), static_cast<std::size_t>(relief.triangles.rows()));
  for (std::size_t v = 0; v < x.size(); ++v) {
    const auto i = static_cast<Eigen::Index>(v);
    EXPECT_NEAR(x[v], relief.vertices(i, 0), 1e-5);
    EXPECT_NEAR(y[v], relief.vertices(i, 1), 1e-5);
    EXPECT_NEAR(z[v], relief.vertices(i, 2), 1e-5);
  }
  for (std::size_t f = 0; f < v1.size(); ++f) {
    const auto i = static_cast<Eigen::Index>(f);
    EXPECT_EQ(v1[f], relief.triangles(i, 0));
    EXPECT_EQ(v2[f], relief.triangles(i, 1));
    EXPECT_EQ(v3[f], relief.triangles(i, 2));
  }
  // The same mesh, the same bytes (lib3mf's UUIDs are derived from the mesh, not drawn).
  br::write_mesh(dir.file("again.3mf"), relief);
  EXPECT_TRUE(file_text(path) == file_text(dir.file("again.3mf")));
}

TEST(Export, MeshFormatComesFromTheExtension) {
  EXPECT_EQ(br::mesh_format_of("a.stl"), br::MeshFormat::Stl);
  EXPECT_EQ(br::mesh_format_of("dir.v2/a.STL"), br::MeshFormat::Stl);
  EXPECT_EQ(br::mesh_format_of("a.Ply"), br::MeshFormat::Ply);
  EXPECT_EQ(br::mesh_format_of("a.obj"), br::MeshFormat::Obj);
  EXPECT_EQ(br::mesh_format_of("a.3MF"), br::MeshFormat::ThreeMf);
  for (const char* bad : {"a.off", "a", "stl", "a.stl.gz"})
    EXPECT_THROW(br::mesh_format_of(bad), br::InvalidInputError) << bad;
}

TEST(Export, StreamMeshWritersWriteTheBytesOfThePathWriters) {
  TempDir dir;
  const br::ReliefMesh relief = br::make_solid(cap_relief(20, false), 1.0);
  for (const auto& [name, format] :
       {std::pair{"m.stl", br::MeshFormat::Stl}, std::pair{"m.ply", br::MeshFormat::Ply},
        std::pair{"m.obj", br::MeshFormat::Obj}}) {
    const std::size_t to_file = br::write_mesh(dir.file(name), relief);
    std::ostringstream stream(std::ios::binary);
    const std::size_t to_stream = br::write_mesh(stream, relief, format);
    EXPECT_EQ(to_stream, to_file) << name;
    EXPECT_EQ(stream.str().size(), to_stream) << name;
    EXPECT_TRUE(stream.str() == file_text(dir.file(name))) << name;
    // Both read back to the mesh written.
    std::ofstream(dir.file(std::string("copy-") + name), std::ios::binary) << stream.str();
    for (const std::string& path : {dir.file(name), dir.file(std::string("copy-") + name)})
      EXPECT_TRUE(matched_triangles(br::read_mesh(path), relief) == own_triangles(relief)) << path;
  }
}

// 3MF is streamed into a stream that can seek (lib3mf patches its zip headers behind it) and
// goes through a buffer otherwise: the same bytes either way, and after whatever the stream
// already held.
TEST(Export, ThreeMfIsTheSameStreamedOrBuffered) {
  TempDir dir;
  const br::ReliefMesh relief = br::make_solid(cap_relief(20, false), 1.0);
  const std::size_t to_file = br::write_mesh(dir.file("m.3mf"), relief);
  const std::string file = file_text(dir.file("m.3mf"));
  ASSERT_EQ(file.size(), to_file);
  ASSERT_EQ(file.rfind("PK", 0), 0u);  // a zip package

  // A stream that cannot seek or tell, like a pipe.
  struct Unseekable : std::streambuf {
    std::string bytes;
    int_type overflow(int_type c) override {
      if (c != traits_type::eof()) bytes.push_back(static_cast<char>(c));
      return c;
    }
    std::streamsize xsputn(const char* s, std::streamsize n) override {
      bytes.append(s, static_cast<std::size_t>(n));
      return n;
    }
  } pipe;
  std::ostream piped(&pipe);
  ASSERT_EQ(piped.tellp(), std::streampos(-1));
  EXPECT_EQ(br::write_mesh(piped, relief, br::MeshFormat::ThreeMf), to_file);
  EXPECT_TRUE(pipe.bytes == file);

  std::ostringstream after(std::ios::binary);
  after << "prefix";
  EXPECT_EQ(br::write_mesh(after, relief, br::MeshFormat::ThreeMf), to_file);
  EXPECT_TRUE(after.str() == "prefix" + file);
}

TEST(Export, StreamPicturesWriteTheBytesOfThePathWriters) {
  TempDir dir;
  const int size = 32;
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), size, size);
  const br::PlanarMesh planar = br::full_grid_mesh(image);
  const br::ReliefMesh relief = br::lift(planar, br::reconstruct_heights(planar, {}));
  std::vector<float> field(size * size);
  for (std::size_t i = 0; i < field.size(); ++i) field[i] = static_cast<float>(i % 97) / 96.0f;
  br::RenderOptions view;
  view.size = 40;

  std::ostringstream heightmap;
  const double top_stream = br::write_heightmap(heightmap, relief, size, size);
  const double top_file = br::write_heightmap(dir.file("h.png"), relief, size, size);
  EXPECT_EQ(top_stream, top_file);
  std::ostringstream preview, triangulation, mask, density, depth_png, depth_exr;
  br::write_mesh_preview(preview, relief, view);
  br::write_mesh_preview(dir.file("p.png"), relief, view);
  br::write_triangulation_picture(triangulation, image, planar);
  br::write_triangulation_picture(dir.file("t.png"), image, planar);
  br::write_mask_picture(mask, size, size, image.foreground);
  br::write_mask_picture(dir.file("m.png"), size, size, image.foreground);
  br::write_field_picture(density, size, size, field);
  br::write_field_picture(dir.file("d.png"), size, size, field);
  br::write_depth_image(depth_png, size, size, field, image.foreground, br::ImageFormat::Png);
  br::write_depth_image(dir.file("z.png"), size, size, field, image.foreground);
  br::write_depth_image(depth_exr, size, size, field, image.foreground, br::ImageFormat::Exr);
  br::write_depth_image(dir.file("z.exr"), size, size, field, image.foreground);

  for (const auto& [file, stream, width, type] :
       {std::tuple{"h.png", &heightmap, size, CV_16UC1}, std::tuple{"p.png", &preview, 40, CV_8UC1},
        std::tuple{"t.png", &triangulation, 4 * size, CV_8UC3},
        std::tuple{"m.png", &mask, size, CV_8UC1}, std::tuple{"d.png", &density, size, CV_8UC1},
        std::tuple{"z.png", &depth_png, size, CV_16UC1}}) {
    EXPECT_TRUE(stream->str() == file_text(dir.file(file))) << file;
    const cv::Mat decoded = decode_png(stream->str());
    EXPECT_EQ(decoded.cols, width) << file;
    EXPECT_EQ(decoded.type(), type) << file;
  }
  EXPECT_TRUE(depth_exr.str() == file_text(dir.file("z.exr")));
  // The mask picture is the mask: set pixels black.
  const cv::Mat m = decode_png(mask.str());
  for (int r = 0; r < size; ++r)
    for (int c = 0; c < size; ++c)
      EXPECT_EQ(m.at<uchar>(r, c), image.foreground[image.index(c, r)] ? 0 : 255);
}

TEST(Export, DepthExrKeepsTheFloatValues) {
  TempDir dir;
  const int w = 7, h = 5;
  std::vector<float> depth(w * h);
  std::vector<std::uint8_t> mask(w * h, 1);
  for (std::size_t i = 0; i < depth.size(); ++i)
    depth[i] = std::ldexp(1.0f + static_cast<float>(i) / 3.0f, static_cast<int>(i) - 12);
  depth[3] = -2.5e-7f;
  depth[4] = 6.02e23f;
  br::write_depth_image(dir.file("z.exr"), w, h, depth, mask);
  // Read back by another implementation (OpenCV's EXR codec, allowed in this test process).
  ::setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 0);
  const cv::Mat back = cv::imread(dir.file("z.exr"), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(back.type(), CV_32FC1);
  ASSERT_EQ(back.cols, w);
  ASSERT_EQ(back.rows, h);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      EXPECT_EQ(back.at<float>(r, c), depth[static_cast<std::size_t>(r) * w + c]) << r << ", " << c;
}

TEST(Export, StreamWritersRefuseBadArraysAndReportFailedStreams) {
  const br::ReliefMesh relief = cap_relief(8, false);
  std::ofstream closed;  // never opened: every write fails
  EXPECT_THROW(br::write_mesh(closed, relief, br::MeshFormat::Stl), br::IOError);
  EXPECT_THROW(br::write_heightmap(closed, relief, 8, 8), br::IOError);
  EXPECT_THROW(br::write_mask_picture(closed, 2, 2, {1, 0, 0, 1}), br::IOError);

  std::ostringstream out;
  br::ReliefMesh bad = relief;
  bad.triangles(0, 1) = static_cast<int>(bad.vertices.rows());
  EXPECT_THROW(br::write_mesh(out, bad, br::MeshFormat::Obj), br::InvalidInputError);
  bad.triangles(0, 1) = -1;
  EXPECT_THROW(br::write_mesh(out, bad, br::MeshFormat::Stl), br::InvalidInputError);
  EXPECT_THROW(br::write_mask_picture(out, 3, 3, {1, 0, 0, 1}), br::InvalidInputError);
  EXPECT_THROW(br::write_field_picture(out, 0, 4, {}), br::InvalidInputError);
  EXPECT_THROW(br::write_depth_image(out, 2, 2, {1, 2, 3, 4}, {1, 1, 1}, br::ImageFormat::Exr),
               br::InvalidInputError);
  EXPECT_THROW(br::write_depth_image(out, 2, 2, {1, 2, 3, 4}, {1, 1, 1, 1}, br::ImageFormat::Tiff),
               br::InvalidInputError);
  EXPECT_TRUE(out.str().empty());
}

// Library messages speak of values; parameter() names the option field for a front end to map
// to its own name (the CLI's flags).
TEST(Export, ErrorsNameOptionFieldsNotFlags) {
  auto field_of = [](auto&& f) -> std::string {
    try {
      f();
    } catch (const br::InvalidInputError& e) {
      EXPECT_EQ(std::string(e.what()).find("--"), std::string::npos) << e.what();
      return e.parameter();
    }
    return "no InvalidInputError";
  };
  const br::ReliefMesh relief = cap_relief(16, false);
  br::ReliefMesh copy = relief;
  EXPECT_EQ(field_of([&] { br::apply_output_scale(copy, {.height = -1.0}); }), "scale.height");
  EXPECT_EQ(field_of([&] { br::apply_output_scale(copy, {.width_mm = -3.0}); }), "scale.width_mm");
  EXPECT_EQ(field_of([&] {
              br::apply_output_scale(copy, {.height = std::numeric_limits<double>::quiet_NaN()});
            }),
            "scale.height");
  br::ReliefMesh flat = relief;
  flat.vertices.col(2).setZero();
  EXPECT_EQ(field_of([&] { br::apply_output_scale(flat, {.height = 2.0}); }), "scale.height");

  br::RenderOptions tiny;
  tiny.size = 4;
  EXPECT_EQ(field_of([&] { br::render_model(relief, tiny); }), "size");
  br::RenderOptions along_up;
  along_up.use_angles = true;
  along_up.elevation_deg = 90;  // looking straight down the up axis
  EXPECT_EQ(field_of([&] { br::render_model(relief, along_up); }), "up");

  const std::vector<double> heights(16 * 16, 1.0);
  br::ErrorMeshOptions one;
  one.max_triangles = 1;
  EXPECT_EQ(field_of([&] { br::error_driven_mesh(heights, 16, 16, one); }), "triangles");
  EXPECT_EQ(field_of([&] { br::error_driven_mesh(heights, 16, 16, {}); }), "");

  TempDir dir;
  br::save_normal_image(dir.file("n.png"),
                        br::render_analytic_normals(br::medallion_scene(), 40, 40), 8);
  br::LoadOptions small;
  small.max_pixels = 1000;
  EXPECT_EQ(field_of([&] { br::load_normal_image(dir.file("n.png"), small); }), "max_pixels");
}

// The STL writer formats its records in parallel, in rounds of chunks: a mesh of several rounds
// (and a partial last chunk) must give the bytes of the plain one-record-after-another format.
TEST(Export, StlOfManyRoundsEqualsTheRecordByRecordFormat) {
  br::ReliefMesh mesh;
  const int nv = 1000, nf = 1200001;
  mesh.vertices.resize(nv, 3);
  for (int v = 0; v < nv; ++v)
    mesh.vertices.row(v) << std::sin(v * 0.37) * 50, std::cos(v * 0.11) * 40, (v % 17) * 0.3;
  mesh.triangles.resize(nf, 3);
  for (int f = 0; f < nf; ++f) mesh.triangles.row(f) << f % nv, (f * 7 + 1) % nv, (f * 13 + 5) % nv;
  std::ostringstream written;
  br::write_mesh(written, mesh, br::MeshFormat::Stl);
  std::string expected(80, '\0');
  const std::string title = "binary STL written by basrelief";
  std::copy(title.begin(), title.end(), expected.begin());
  auto put = [&expected](const auto& value) {
    expected.append(reinterpret_cast<const char*>(&value), sizeof value);
  };
  put(static_cast<std::uint32_t>(nf));
  for (int f = 0; f < nf; ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.triangles(f, 0));
    const Eigen::Vector3d b = mesh.vertices.row(mesh.triangles(f, 1));
    const Eigen::Vector3d c = mesh.vertices.row(mesh.triangles(f, 2));
    Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() > 0) n /= n.norm();
    for (const Eigen::Vector3d& v : {n, a, b, c})
      for (int k = 0; k < 3; ++k) put(static_cast<float>(v[k]));
    put(std::uint16_t{0});
  }
  ASSERT_EQ(written.str().size(), 84u + 50u * nf);
  EXPECT_TRUE(written.str() == expected);
}

// A stream that stops taking bytes part way (a full disk) while the next round is formatted:
// the failure reaches the caller as an exception, whether the stream throws it or only sets its
// state (a throwing stream ended the process: ByteSink flushed from its destructor).
TEST(Export, StlWriteThatFailsPartWayThrowsToTheCaller) {
  br::ReliefMesh mesh;
  const int nv = 100, nf = 600000;  // five rounds of eight chunks
  mesh.vertices.resize(nv, 3);
  for (int v = 0; v < nv; ++v) mesh.vertices.row(v) << v, v * 0.5, v % 7;
  mesh.triangles.resize(nf, 3);
  for (int f = 0; f < nf; ++f) mesh.triangles.row(f) << f % nv, (f + 1) % nv, (f + 2) % nv;
  struct Full : std::streambuf {
    std::size_t taken = 0, room = 10'000'000;
    int_type overflow(int_type c) override {
      if (taken >= room) return traits_type::eof();
      ++taken;
      return c;
    }
    std::streamsize xsputn(const char*, std::streamsize n) override {
      if (taken + static_cast<std::size_t>(n) > room) return 0;
      taken += static_cast<std::size_t>(n);
      return n;
    }
  };
  for (const bool throws : {false, true}) {
    Full full;
    std::ostream out(&full);
    if (throws) out.exceptions(std::ios::badbit | std::ios::failbit);
    EXPECT_ANY_THROW(br::write_mesh(out, mesh, br::MeshFormat::Stl)) << throws;
  }
}

namespace {
std::string contents(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
void put_file(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}
int files_in(const std::string& folder) {
  int n = 0;
  for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator(folder)) ++n;
  return n;
}
}  // namespace

// replace_file exchanges the new file with an existing one and unlinks the old: the target holds
// the new bytes, and neither the old file nor the temporary name is left.
TEST(Export, ReplacingAFileLeavesTheNewOneAndNothingElse) {
  TempDir dir;
  put_file(dir.file("out.stl"), "old contents, longer than the new");
  put_file(dir.file(".out.stl.part"), "new");
  br::replace_file(dir.file(".out.stl.part"), dir.file("out.stl"));
  EXPECT_EQ(contents(dir.file("out.stl")), "new");
  EXPECT_FALSE(std::filesystem::exists(dir.file(".out.stl.part")));
  EXPECT_EQ(files_in(dir.path().string()), 1);
  // No file there yet: a rename.
  put_file(dir.file(".b.part"), "b");
  br::replace_file(dir.file(".b.part"), dir.file("b.stl"));
  EXPECT_EQ(contents(dir.file("b.stl")), "b");
  EXPECT_EQ(files_in(dir.path().string()), 2);
}

// A folder in the way is not exchanged (the file would take its place): an error, and both stay.
TEST(Export, ReplacingAFolderIsAnErrorThatLeavesBoth) {
  TempDir dir;
  std::filesystem::create_directory(dir.file("out.stl"));
  put_file(dir.file("out.stl/inside"), "kept");
  put_file(dir.file(".out.stl.part"), "new");
  EXPECT_THROW(br::replace_file(dir.file(".out.stl.part"), dir.file("out.stl")), br::IOError);
  EXPECT_TRUE(std::filesystem::is_directory(dir.file("out.stl")));
  EXPECT_EQ(contents(dir.file("out.stl/inside")), "kept");
  EXPECT_EQ(contents(dir.file(".out.stl.part")), "new");
}
