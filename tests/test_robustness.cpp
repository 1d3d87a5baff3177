// Hostile and broken inputs (issue 9): each gives a typed error with one line, or a correct
// result; never a crash, a hang or a memory blow-up. Inputs that showed a bug are kept in
// tests/regressions/ (its README says what each did).
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <zlib.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <assimp/Importer.hpp>
#include <bit>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <sstream>

#include "basrelief/export.h"
#include "basrelief/io.h"
#include "basrelief/render.h"
#include "test_helpers.h"

namespace br = basrelief;
using br::testing::TempDir;

namespace {

const std::filesystem::path kRegressions = BASRELIEF_REGRESSIONS;

#if defined(__SANITIZE_ADDRESS__)  // gcc
constexpr bool kUnderAsan = true;
#elif defined(__has_feature)  // clang
constexpr bool kUnderAsan = __has_feature(address_sanitizer);
#else
constexpr bool kUnderAsan = false;
#endif

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A mesh whose triangles are all valid indices and whose coordinates are finite.
::testing::AssertionResult well_formed(const br::ReliefMesh& m) {
  if (m.triangles.rows() == 0) return ::testing::AssertionFailure() << "no triangles";
  if (!m.vertices.allFinite()) return ::testing::AssertionFailure() << "non-finite vertex";
  if (m.triangles.minCoeff() < 0 || m.triangles.maxCoeff() >= m.vertices.rows())
    return ::testing::AssertionFailure() << "index out of range";
  return ::testing::AssertionSuccess();
}

// The triangles as coordinate triples, each rotated to start at its smallest corner (keeping
// its orientation), sorted: equal for meshes that differ only in numbering.
using Corner = std::array<double, 3>;
std::vector<std::array<Corner, 3>> canonical(const br::ReliefMesh& m) {
  std::vector<std::array<Corner, 3>> out;
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f) {
    std::array<Corner, 3> t;
    for (int k = 0; k < 3; ++k)
      for (int a = 0; a < 3; ++a) t[k][a] = m.vertices(m.triangles(f, k), a);
    std::rotate(t.begin(), std::min_element(t.begin(), t.end()), t.end());
    out.push_back(t);
  }
  std::sort(out.begin(), out.end());
  return out;
}

// A small closed mesh with float-exact coordinates: an octahedron stretched on each axis.
br::ReliefMesh octahedron() {
  br::ReliefMesh m;
  m.vertices.resize(6, 3);
  m.vertices << 2, 0, 0, -2, 0, 0, 0, 1.5, 0, 0, -1.5, 0, 0, 0, 1, 0, 0, -0.5;
  m.triangles.resize(8, 3);
  m.triangles << 0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5;
  return m;
}

std::string number(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

std::string ply_ascii(const br::ReliefMesh& m) {
  std::string s = "ply\nformat ascii 1.0\ncomment by the tests\nelement vertex " +
                  std::to_string(m.vertices.rows()) +
                  "\nproperty double x\nproperty double y\nproperty double z\n"
                  "property uchar red\nelement face " +
                  std::to_string(m.triangles.rows()) +
                  "\nproperty list uchar int vertex_indices\nproperty float quality\n"
                  "element edge 0\nproperty int vertex1\nend_header\n";
  for (Eigen::Index v = 0; v < m.vertices.rows(); ++v)
    s += number(m.vertices(v, 0)) + " " + number(m.vertices(v, 1)) + " " +
         number(m.vertices(v, 2)) + " 255\n";
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f)
    s += "3 " + std::to_string(m.triangles(f, 0)) + " " + std::to_string(m.triangles(f, 1)) + " " +
         std::to_string(m.triangles(f, 2)) + " 0.5\n";
  return s;
}

template <class T>
void put(std::string& s, T value, bool big) {
  auto b = std::bit_cast<std::array<char, sizeof(T)>>(value);
  if (big) std::reverse(b.begin(), b.end());
  s.append(b.data(), b.size());
}

// Binary PLY with float coordinates, an extra property per vertex, and an element before the
// vertices, in either byte order; `index` overrides one corner (to write a bad one).
std::string ply_binary(const br::ReliefMesh& m, bool big, std::int64_t bad_index = 0) {
  std::string s =
      std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") +
      " 1.0\nelement material 1\nproperty ushort shininess\nelement vertex " +
      std::to_string(m.vertices.rows()) +
      "\nproperty float x\nproperty float y\nproperty float z\nproperty short s\n"
      "element face " +
      std::to_string(m.triangles.rows()) + "\nproperty list uchar int vertex_indices\nend_header\n";
  put<std::uint16_t>(s, 7, big);
  for (Eigen::Index v = 0; v < m.vertices.rows(); ++v) {
    for (int k = 0; k < 3; ++k) put(s, static_cast<float>(m.vertices(v, k)), big);
    put<std::int16_t>(s, -3, big);
  }
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f) {
    put<std::uint8_t>(s, 3, big);
    for (int k = 0; k < 3; ++k)
      put(s,
          static_cast<std::int32_t>(f == 0 && k == 2 && bad_index ? bad_index : m.triangles(f, k)),
          big);
  }
  return s;
}

std::string stl_ascii(const br::ReliefMesh& m) {
  std::string s = "solid test object\n";
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f) {
    s += "  facet normal 0 0 0\n    outer loop\n";
    for (int k = 0; k < 3; ++k) {
      const auto v = m.vertices.row(m.triangles(f, k));
      s += "      vertex " + number(v(0)) + " " + number(v(1)) + " " + number(v(2)) + "\n";
    }
    s += "    endloop\n  endfacet\n";
  }
  return s + "endsolid test object\n";
}

std::string off(const br::ReliefMesh& m) {
  std::string s = "OFF\n# a comment\n" + std::to_string(m.vertices.rows()) + " " +
                  std::to_string(m.triangles.rows()) + " 0\n";
  for (Eigen::Index v = 0; v < m.vertices.rows(); ++v)
    s += number(m.vertices(v, 0)) + " " + number(m.vertices(v, 1)) + " " +
         number(m.vertices(v, 2)) + "\n";
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f)
    s += "3 " + std::to_string(m.triangles(f, 0)) + " " + std::to_string(m.triangles(f, 1)) + " " +
         std::to_string(m.triangles(f, 2)) + "\n";
  return s;
}

// OBJ with texture coordinates and normals in the face corners, negative (relative) indices
// for half the faces, a group and a material line.
std::string obj(const br::ReliefMesh& m) {
  std::string s = "# test\nmtllib none.mtl\no thing\n";
  for (Eigen::Index v = 0; v < m.vertices.rows(); ++v)
    s += "v " + number(m.vertices(v, 0)) + " " + number(m.vertices(v, 1)) + " " +
         number(m.vertices(v, 2)) + "\nvt 0 0\nvn 0 0 1\n";
  s += "g part\nusemtl x\n";
  const auto nv = m.vertices.rows();
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f) {
    s += "f";
    for (int k = 0; k < 3; ++k) {
      const long long i = m.triangles(f, k);
      s += ' ';
      s += std::to_string(f % 2 ? i - nv : i + 1);
      s += "/1/1";
    }
    s += "\n";
  }
  return s;
}

struct Format {
  std::string extension;
  std::string bytes;
};

std::vector<Format> every_format(const br::ReliefMesh& m) {
  return {{".ply", ply_ascii(m)},
          {".ply", ply_binary(m, false)},
          {".ply", ply_binary(m, true)},
          {".stl", stl_ascii(m)},
          {".off", off(m)},
          {".obj", obj(m)}};
}

// Runs the CLI; returns its exit status, its peak resident memory in MB and its CPU time. A run
// still going after two minutes is killed (SIGALRM: exit_code -1), so a hang fails its test.
struct Measured {
  int exit_code = -1;
  double peak_mb = 0;
  double cpu_seconds = 0;
};
Measured run_measured(const std::vector<std::string>& args, const std::string& err = "/dev/null") {
  const pid_t pid = ::fork();
  if (pid == 0) {
    std::vector<char*> argv;
    std::string cli = BASRELIEF_CLI;
    argv.push_back(cli.data());
    std::vector<std::string> copy = args;
    for (auto& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (!std::freopen(err.c_str(), "w", stderr)) ::_exit(126);
    ::alarm(120);
    ::execv(cli.c_str(), argv.data());
    ::_exit(127);
  }
  int status = 0;
  rusage usage{};
  ::wait4(pid, &status, 0, &usage);
  const auto seconds = [](const timeval& t) { return t.tv_sec + t.tv_usec * 1e-6; };
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, usage.ru_maxrss / 1024.0,
          seconds(usage.ru_utime) + seconds(usage.ru_stime)};
}

bool is_image_path(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  return ext == ".png" || ext == ".tif" || ext == ".tiff" || ext == ".exr";
}

// The command's stderr must be exactly one line of its own.
::testing::AssertionResult one_line_of_ours(const std::string& err) {
  if (std::count(err.begin(), err.end(), '\n') != 1 || err.back() != '\n' ||
      err.rfind("basrelief: ", 0) != 0)
    return ::testing::AssertionFailure() << "stderr:\n" << err;
  return ::testing::AssertionSuccess();
}

// The PNG with the bytes of its image data changed and the chunk's CRC made right again, so that
// only the decoder can tell.
std::string damage_png_data(std::string png, std::mt19937& random, int flips) {
  std::size_t at = 8;
  auto u8 = [&](std::size_t i) {
    return static_cast<std::uint32_t>(static_cast<std::uint8_t>(png[i]));
  };
  while (at + 12 <= png.size()) {
    const std::uint32_t n = (u8(at) << 24) | (u8(at + 1) << 16) | (u8(at + 2) << 8) | u8(at + 3);
    if (png.compare(at + 4, 4, "IDAT") == 0 && n > 0) {
      for (int k = 0; k < flips; ++k)
        png[at + 8 + random() % n] ^= static_cast<char>(1 + random() % 255);
      const auto crc = static_cast<std::uint32_t>(
          crc32(0, reinterpret_cast<const Bytef*>(png.data() + at + 4), n + 4));
      for (int k = 0; k < 4; ++k) png[at + 8 + n + k] = static_cast<char>(crc >> (24 - 8 * k));
      break;
    }
    at += 12 + n;
  }
  return png;
}

}  // namespace

// Every file under tests/regressions/ once crashed, hung, aborted or blew up memory; each must
// now give the outcome below, and a model that reads must also render.
TEST(Regressions, EachInputGivesItsOutcome) {
  enum Outcome { kIOError, kInvalid, kReads };
  const std::map<std::string, std::pair<Outcome, int>> expected = {
      {"ply-face-index-out-of-range.ply", {kInvalid, 0}},
      {"ply-negative-face-index.ply", {kInvalid, 0}},
      {"stl-huge-coordinates.stl", {kReads, 2}},
      {"ply-no-end-header.ply", {kIOError, 0}},
      {"ply-missing-face-line.ply", {kIOError, 0}},
      {"ply-body-on-one-line.ply", {kReads, 1}},
      {"ply-binary-truncated.ply", {kIOError, 0}},
      {"off-huge-face-count.off", {kIOError, 0}},
      {"off-huge-vertex-count.off", {kIOError, 0}},
      {"obj-opposed-flat-faces.obj", {kReads, 3}},
      {"ply-named-glb.glb", {kIOError, 0}},
      {"ply-face-index-1e300.ply", {kInvalid, 0}},
      {"gltf-accessor-past-buffer-view.gltf", {kIOError, 0}},
  };
  for (const auto& [name, outcome] : expected) {
    SCOPED_TRACE(name);
    const std::string path = (kRegressions / name).string();
    ASSERT_TRUE(std::filesystem::exists(path));
    switch (outcome.first) {
      case kIOError:
        EXPECT_THROW(br::read_mesh(path), br::IOError);
        break;
      case kInvalid:
        EXPECT_THROW(br::read_mesh(path), br::InvalidInputError);
        break;
      case kReads: {
        const br::ReliefMesh m = br::read_mesh(path);
        EXPECT_TRUE(well_formed(m));
        EXPECT_EQ(m.triangles.rows(), outcome.second);
        for (const bool angles : {false, true}) {
          br::RenderOptions view;
          view.size = 32;
          view.use_angles = angles;
          view.azimuth_deg = 37;
          view.elevation_deg = 21;
          const br::RenderedModel r = br::render_model(m, view);
          EXPECT_GT(std::count(r.image.foreground.begin(), r.image.foreground.end(), 1), 30);
          for (std::size_t i = 0; i < r.image.pixel_count(); ++i) {
            if (!r.image.foreground[i]) continue;
            ASSERT_NEAR(r.image.normals[i].norm(), 1, 1e-5) << i;
          }
        }
        break;
      }
    }
  }
}

// Every kept input is explained in the folder's README, and every model there reads or fails
// cleanly (this covers the fuzzers' findings, which are added as files).
TEST(Regressions, EveryFileIsDescribedAndFailsCleanly) {
  const std::string readme = read_bytes((kRegressions / "README.md").string());
  ASSERT_FALSE(readme.empty());
  for (const auto& entry : std::filesystem::directory_iterator(kRegressions)) {
    const std::string name = entry.path().filename().string();
    if (name == "README.md") continue;
    SCOPED_TRACE(name);
    EXPECT_NE(readme.find(name), std::string::npos) << "not in tests/regressions/README.md";
    if (is_image_path(name)) {
      try {
        br::load_normal_image(entry.path().string());
      } catch (const br::Error& e) {
        EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
      }
      continue;
    }
    if (!br::is_model_path(name)) continue;
    try {
      const br::ReliefMesh m = br::read_mesh(entry.path().string());
      EXPECT_TRUE(well_formed(m));
      br::RenderOptions view;
      view.size = 32;
      br::render_model(m, view);
    } catch (const br::Error& e) {
      EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
    }
  }
}

TEST(ReadMesh, EveryFormatGivesTheSameMesh) {
  TempDir dir;
  const br::ReliefMesh m = octahedron();
  const auto want = canonical(m);
  int n = 0;
  for (const Format& f : every_format(m)) {
    const std::string path = dir.file(std::to_string(n++) + f.extension);
    write_bytes(path, f.bytes);
    SCOPED_TRACE(path);
    const br::ReliefMesh got = br::read_mesh(path);
    EXPECT_EQ(got.vertices.rows(), 6);
    EXPECT_EQ(canonical(got), want);
  }
  // And what basrelief itself writes.
  for (const char* ext : {".stl", ".ply", ".obj"}) {
    const std::string path = dir.file(std::string("w") + ext);
    br::write_mesh(path, m);
    EXPECT_EQ(canonical(br::read_mesh(path)), want) << ext;
  }
}

TEST(ReadMesh, PolygonsAreSplitInsideTheirOutline) {
  TempDir dir;
  // A concave quad (a dart, reflex at its second corner) and a convex pentagon: the triangles keep
  // the polygon's orientation and their areas add up to its area (a fan from the first corner
  // splits the dart into a triangle of area 8 and an inverted one of area 2).
  write_bytes(dir.file("p.obj"),
              "v 0 0 0\nv 2 1 0\nv 4 0 0\nv 2 4 0\n"
              "v 10 0 0\nv 12 0 0\nv 13 2 0\nv 11 3 0\nv 9 2 0\n"
              "f 1 2 3 4\nf 5 6 7 8 9\n");
  const br::ReliefMesh m = br::read_mesh(dir.file("p.obj"));
  ASSERT_EQ(m.triangles.rows(), 2 + 3);
  double dart = 0, pentagon = 0;
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f) {
    const Eigen::Vector3d a = m.vertices.row(m.triangles(f, 0)),
                          b = m.vertices.row(m.triangles(f, 1)),
                          c = m.vertices.row(m.triangles(f, 2));
    const double z = 0.5 * (b - a).cross(c - a).z();
    EXPECT_GT(z, 0) << "every triangle keeps the polygon's orientation";
    (a.x() < 8 ? dart : pentagon) += z;
  }
  EXPECT_DOUBLE_EQ(dart, 6.0);      // shoelace formula
  EXPECT_DOUBLE_EQ(pentagon, 8.0);  // shoelace formula
}

TEST(ReadMesh, OutOfRangeAndNegativeIndicesAreRefused) {
  TempDir dir;
  const br::ReliefMesh m = octahedron();
  for (const bool big : {false, true})
    for (const std::int64_t bad : {6LL, -1LL, 1LL << 30, -(1LL << 31)}) {
      const std::string path = dir.file("bad.ply");
      write_bytes(path, ply_binary(m, big, bad));
      EXPECT_THROW(br::read_mesh(path), br::InvalidInputError) << bad << (big ? " big" : " little");
    }
  write_bytes(dir.file("bad.off"), "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
  EXPECT_THROW(br::read_mesh(dir.file("bad.off")), br::InvalidInputError);
  write_bytes(dir.file("bad.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n");
  EXPECT_THROW(br::read_mesh(dir.file("bad.obj")), br::InvalidInputError);
  write_bytes(dir.file("neg.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n");
  EXPECT_THROW(br::read_mesh(dir.file("neg.obj")), br::InvalidInputError);
  write_bytes(dir.file("nan.obj"), "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n");
  EXPECT_THROW(br::read_mesh(dir.file("nan.obj")), br::InvalidInputError);
}

// Every prefix of a valid file, and the file with one byte changed at each position, either
// reads as a well-formed mesh or throws one of the library's errors (Assimp's PLY reader hung,
// aborted or read out of bounds on several of these).
TEST(ReadMesh, TruncatedAndCorruptedFilesFailCleanly) {
  TempDir dir;
  br::ReliefMesh m = octahedron();
  m.triangles.conservativeResize(3, 3);  // keeps the files short
  std::vector<Format> formats = every_format(m);
  std::string stl_binary;
  {
    const std::string path = dir.file("b.stl");
    br::write_mesh(path, m);
    formats.push_back({".stl", read_bytes(path)});
  }
  std::size_t tried = 0, read = 0;
  for (const Format& f : formats) {
    auto attempt = [&](const std::string& bytes) {
      // A new file each time: rewriting one in place makes ext4 flush it to disk at every close.
      const std::string path = dir.file(std::to_string(tried) + f.extension);
      write_bytes(path, bytes);
      const struct Remove {
        std::string p;
        ~Remove() { std::filesystem::remove(p); }
      } remove{path};
      ++tried;
      try {
        const br::ReliefMesh got = br::read_mesh(path);
        ASSERT_TRUE(well_formed(got)) << f.extension << " " << bytes.size() << " bytes";
        ++read;
      } catch (const br::Error& e) {
        ASSERT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
      }
    };
    for (std::size_t n = 0; n < f.bytes.size(); ++n) attempt(f.bytes.substr(0, n));
    for (std::size_t i = 0; i < f.bytes.size(); ++i)
      for (const char c : {'\0', '\xff', '9', '-', ' ', '\n', 'e'}) {
        std::string b = f.bytes;
        b[i] = c;
        attempt(b);
      }
  }
  EXPECT_GT(tried, 5000u);
  EXPECT_GT(read, 100u);  // many corruptions (in a number, a comment) leave a valid mesh
}

TEST(ReadMesh, RepeatedAndDegenerateFacesAndStrayVerticesAreDropped) {
  TempDir dir;
  std::string s = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1e30 1e30 1e30\nv 0 0 0\n";
  for (int k = 0; k < 20000; ++k) s += "f 1 2 3\nf 2 3 1\nf 3 2 1\nf 1 1 2\nf 5 2 3\n";
  write_bytes(dir.file("many.obj"), s);
  const br::ReliefMesh m = br::read_mesh(dir.file("many.obj"));
  EXPECT_EQ(m.triangles.rows(), 1);
  EXPECT_EQ(m.vertices.rows(), 3);  // the stray vertex at 1e30 and the copy of vertex 1 are gone
  EXPECT_LE(m.vertices.maxCoeff(), 1.0);
  EXPECT_EQ(canonical(m)[0], (std::array<Corner, 3>{Corner{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}));
}

// An OBJ of 2 million faces on 3 vertices (16 MB): Assimp's reader alone peaked at 455 MB (27
// bytes a byte of file), and ray casting tested every copy at every pixel (10 million took over
// 5 minutes and 3.8 GB). Now it is one triangle.
TEST(ReadMesh, AFileOfRepeatedFacesStaysSmallInMemory) {
  TempDir dir;
  {
    std::ofstream out(dir.file("many.obj"));
    out << "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    const std::string face = "f 1 2 3\n";
    std::string block;
    for (int k = 0; k < 10000; ++k) block += face;
    for (int k = 0; k < 200; ++k) out << block;
  }
  const Measured r =
      run_measured({"render", dir.file("many.obj"), "-o", dir.file("n.png"), "--size", "64"});
  EXPECT_EQ(r.exit_code, 0);
  // The file is 16 MB; reading it holds the file and about 24 bytes a triangle for a moment
  // (140 MB measured; 206 MB under AddressSanitizer, whose allocator keeps more).
  constexpr double kLimit = kUnderAsan ? 350 : 250;
  EXPECT_LT(r.peak_mb, kLimit) << "peak resident memory, MB";
}

TEST(RenderModel, HugeTinyAndFarModelsRenderLikeAUnitOne) {
  const br::ReliefMesh unit = br::uv_sphere(24, 12);
  br::RenderOptions view;
  view.size = 96;
  view.azimuth_deg = 20;
  view.elevation_deg = 15;
  view.use_angles = true;
  const br::RenderedModel ref = br::render_model(unit, view);
  const std::size_t covered = static_cast<std::size_t>(
      std::count(ref.image.foreground.begin(), ref.image.foreground.end(), 1));
  ASSERT_GT(covered, 4000u);
  for (const auto& [scale, shift] :
       std::vector<std::pair<double, double>>{{1e32, 0}, {1e-30, 0}, {1e30, 3e30}, {1, 1e3}}) {
    SCOPED_TRACE(std::to_string(scale) + " " + std::to_string(shift));
    br::ReliefMesh m = unit;
    m.vertices = (m.vertices.array() * scale + shift).matrix();
    const br::RenderedModel r = br::render_model(m, view);
    ASSERT_EQ(r.image.width, ref.image.width);
    ASSERT_EQ(r.image.height, ref.image.height);
    EXPECT_NEAR(r.pixel_size / scale, ref.pixel_size, 1e-9 * ref.pixel_size);
    std::size_t differ = 0;
    double worst = 0, depth = 0;
    for (std::size_t i = 0; i < r.image.pixel_count(); ++i) {
      if (r.image.foreground[i] != ref.image.foreground[i]) {
        ++differ;
        continue;
      }
      if (!ref.image.foreground[i]) continue;
      worst = std::max(worst, double((r.image.normals[i] - ref.image.normals[i]).norm()));
      depth = std::max(depth, std::abs(r.depth[i] / scale - ref.depth[i]));
    }
    EXPECT_LE(differ, covered / 200) << "pixels covered in one render and not the other";
    EXPECT_LT(worst, 0.05);
    EXPECT_LT(depth, 0.01);
  }
}

TEST(RenderModel, RefusesBadIndicesAndAbsurdSizes) {
  br::ReliefMesh m = octahedron();
  m.triangles(3, 1) = 6;
  EXPECT_THROW(br::render_model(m), br::InvalidInputError);
  m.triangles(3, 1) = -1;
  EXPECT_THROW(br::render_model(m), br::InvalidInputError);
  m = octahedron();
  m.vertices *= 1e300;  // finite, but no float (the depth image) can hold it
  EXPECT_THROW(br::render_model(m), br::InvalidInputError);
  m = octahedron();
  m.vertices *= 1e-300;
  EXPECT_THROW(br::render_model(m), br::InvalidInputError);
}

// Assimp's reading of a file, as read_mesh did before it had readers of its own: the triangles
// as coordinate triples (float), without the ones with a repeated corner, each once.
std::vector<std::array<Corner, 3>> assimp_triangles(const std::string& path) {
  Assimp::Importer importer;
  const aiScene* scene =
      importer.ReadFile(path, aiProcess_Triangulate | aiProcess_PreTransformVertices);
  EXPECT_TRUE(scene) << importer.GetErrorString();
  std::set<std::array<Corner, 3>> out;
  if (!scene) return {};
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[m];
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      if (mesh->mFaces[f].mNumIndices != 3) continue;
      std::array<Corner, 3> t;
      for (int k = 0; k < 3; ++k) {
        const aiVector3D& p = mesh->mVertices[mesh->mFaces[f].mIndices[k]];
        t[k] = {p.x, p.y, p.z};
      }
      if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;
      std::rotate(t.begin(), std::min_element(t.begin(), t.end()), t.end());
      // Repeated triangles count once, in either orientation.
      std::array<Corner, 3> flipped = {t[0], t[2], t[1]};
      if (!out.count(flipped)) out.insert(t);
    }
  }
  return {out.begin(), out.end()};
}

// The same triangles, coordinate for coordinate within `tolerance` (relative): Assimp's number
// parsing is not correctly rounded (it differs from strtod in the last bit of some floats).
void expect_same(const std::vector<std::array<Corner, 3>>& got,
                 const std::vector<std::array<Corner, 3>>& want, double tolerance = 0) {
  ASSERT_EQ(got.size(), want.size());
  std::size_t differ = 0;
  for (std::size_t f = 0; f < got.size(); ++f)
    for (int k = 0; k < 3; ++k)
      for (int a = 0; a < 3; ++a)
        if (std::abs(got[f][k][a] - want[f][k][a]) > tolerance * (1 + std::abs(want[f][k][a]))) {
          if (!differ)
            ADD_FAILURE() << "triangle " << f << ": " << ::testing::PrintToString(got[f])
                          << " against " << ::testing::PrintToString(want[f]);
          ++differ;
        }
  EXPECT_EQ(differ, 0u) << "coordinates that differ";
}

// The readers of our own against Assimp on the shared models (OBJ, OFF and GLB as given; PLY and
// STL as basrelief writes them): the same triangles, coordinate for coordinate (in float, as Assimp
// reads).
TEST(ReadMesh, SharedModelsReadAsAssimpReadsThem) {
  const std::filesystem::path models = std::filesystem::path(BASRELIEF_DATA_DIR) / "models";
  if (!std::filesystem::exists(models)) GTEST_SKIP() << "no shared models";
  TempDir dir;
  int compared = 0;
  for (const auto& entry : std::filesystem::directory_iterator(models)) {
    const std::string ext = entry.path().extension().string();
    if (ext != ".obj" && ext != ".off" && ext != ".glb") continue;
    SCOPED_TRACE(entry.path().filename().string());
    br::ReliefMesh m = br::read_mesh(entry.path().string());
    EXPECT_TRUE(well_formed(m));
    m.vertices = m.vertices.cast<float>().cast<double>();
    expect_same(canonical(m), assimp_triangles(entry.path().string()), 1e-6);
    ++compared;
    if (compared > 3) continue;  // the binary formats on a few models
    for (const char* out : {".stl", ".ply"}) {
      const std::string path = dir.file(std::string("m") + out);
      br::write_mesh(path, m);
      expect_same(canonical(br::read_mesh(path)), canonical(m));
      expect_same(canonical(br::read_mesh(path)), assimp_triangles(path), 1e-6);
    }
  }
  EXPECT_GT(compared, 5);
}

// A sheet with both orientations (a double-sided quad): the vertex normals cancel to zero, and
// every pixel falls back to the facet's normal, (0, 0, 1) here. The fallback once divided by
// the zero length (normals of length 1e12; found by fuzz_model).
TEST(RenderModel, CancelledVertexNormalsFallBackToTheFacet) {
  br::ReliefMesh m;
  m.vertices.resize(4, 3);
  m.vertices << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0;
  m.triangles.resize(4, 3);
  m.triangles << 0, 1, 2, 0, 2, 3, 0, 2, 1, 0, 3, 2;
  br::RenderOptions view;
  view.size = 32;
  const br::RenderedModel r = br::render_model(m, view);
  std::size_t covered = 0;
  for (std::size_t i = 0; i < r.image.pixel_count(); ++i) {
    if (!r.image.foreground[i]) continue;
    ++covered;
    ASSERT_NEAR((r.image.normals[i] - Eigen::Vector3f::UnitZ()).norm(), 0, 1e-6) << i;
  }
  EXPECT_GT(covered, 500u);
}

std::string base64(const std::string& bytes) {
  static const char* const kDigits =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    const std::size_t n = std::min<std::size_t>(3, bytes.size() - i);
    std::uint32_t v = 0;
    for (std::size_t k = 0; k < 3; ++k)
      v = (v << 8) | (k < n ? static_cast<std::uint8_t>(bytes[i + k]) : 0u);
    for (std::size_t k = 0; k < 4; ++k)
      out.push_back(k <= n ? kDigits[(v >> (18 - 6 * k)) & 63] : '=');
  }
  return out;
}

// A glTF scene with a node hierarchy and all three triangle modes: a unit square (two
// triangles, counter-clockwise seen from +z) placed by three nodes:
// - node 0 (translation 10,0,0, scale 2) > node 1 (90 degrees about z): indexed triangles;
// - node 2, a matrix mirroring x and moving +20 in y: a strip without indices;
// - node 3 (translation 0,-20,0): a fan.
// `uri` names the buffer (a base64 data uri by default; empty for a GLB's binary chunk).
std::string gltf_scene(const std::string& buffer, const std::string& uri) {
  const std::string source = uri.empty() ? "" : R"(,"uri":")" + uri + "\"";
  return R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0,2,3]}],)"
         R"("nodes":[{"translation":[10,0,0],"scale":[2,2,2],"children":[1]},)"
         R"({"rotation":[0,0,0.7071067811865476,0.7071067811865476],"mesh":0},)"
         R"({"matrix":[-1,0,0,0,0,1,0,0,0,0,1,0,0,20,0,1],"mesh":1},)"
         R"({"translation":[0,-20,0],"mesh":2}],)"
         R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1}]},)"
         R"({"primitives":[{"attributes":{"POSITION":0},"mode":5}]},)"
         R"({"primitives":[{"attributes":{"POSITION":0},"indices":2,"mode":6}]}],)"
         R"("buffers":[{"byteLength":)" +
         std::to_string(buffer.size()) + source +
         R"(}],"bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":48},)"
         R"({"buffer":0,"byteOffset":48,"byteLength":12},{"buffer":0,"byteOffset":60,"byteLength":8}],)"
         R"("accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3"},)"
         R"({"bufferView":1,"componentType":5123,"count":6,"type":"SCALAR"},)"
         R"({"bufferView":2,"componentType":5123,"count":4,"type":"SCALAR"}]})";
}

std::string gltf_buffer() {
  std::string b;
  for (const float v : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f, 1.f, 1.f, 0.f})
    put(b, v, false);
  for (const std::uint16_t i : {0, 1, 2, 2, 1, 3}) put(b, i, false);
  for (const std::uint16_t i : {0, 1, 3, 2}) put(b, i, false);
  return b;
}

TEST(ReadMesh, GltfNodesPlaceTheirMeshesAndKeepThemFacingOut) {
  TempDir dir;
  const std::string buffer = gltf_buffer();
  write_bytes(dir.file("s.gltf"),
              gltf_scene(buffer, "data:application/octet-stream;base64," + base64(buffer)));
  // The same as a separate .bin beside it (its name percent-encoded), and as GLB.
  write_bytes(dir.file("my buffer.bin"), buffer);
  write_bytes(dir.file("f.gltf"), gltf_scene(buffer, "my%20buffer.bin"));
  std::string json = gltf_scene(buffer, "");
  json.resize((json.size() + 3) / 4 * 4, ' ');
  std::string glb = "glTF";
  put<std::uint32_t>(glb, 2, false);
  put<std::uint32_t>(glb, static_cast<std::uint32_t>(12 + 8 + json.size() + 8 + buffer.size()),
                     false);
  put<std::uint32_t>(glb, static_cast<std::uint32_t>(json.size()), false);
  glb += "JSON" + json;
  put<std::uint32_t>(glb, static_cast<std::uint32_t>(buffer.size()), false);
  glb += std::string("BIN\0", 4) + buffer;
  write_bytes(dir.file("s.glb"), glb);

  std::vector<Corner> want = {{10, 0, 0},  {10, 2, 0},  {8, 0, 0},   {8, 2, 0},    // node 1
                              {0, 20, 0},  {-1, 20, 0}, {0, 21, 0},  {-1, 21, 0},  // node 2
                              {0, -20, 0}, {1, -20, 0}, {0, -19, 0}, {1, -19, 0}};
  std::sort(want.begin(), want.end());
  for (const char* name : {"s.gltf", "f.gltf", "s.glb"}) {
    SCOPED_TRACE(name);
    const br::ReliefMesh m = br::read_mesh(dir.file(name));
    ASSERT_EQ(m.triangles.rows(), 6);
    std::vector<Corner> got;
    for (Eigen::Index v = 0; v < m.vertices.rows(); ++v) {
      Corner c;
      for (int k = 0; k < 3; ++k) c[k] = std::round(m.vertices(v, k) * 1e6) / 1e6 + 0.0;
      got.push_back(c);
    }
    std::sort(got.begin(), got.end());
    EXPECT_EQ(got, want);
    double area = 0;
    for (Eigen::Index f = 0; f < m.triangles.rows(); ++f) {
      const Eigen::Vector3d a = m.vertices.row(m.triangles(f, 0)),
                            b = m.vertices.row(m.triangles(f, 1)),
                            c = m.vertices.row(m.triangles(f, 2));
      const double z = 0.5 * (b - a).cross(c - a).z();
      EXPECT_GT(z, 0) << "triangle " << f << " turned away (the mirror must not flip it)";
      area += z;
    }
    EXPECT_NEAR(area, 4 + 1 + 1, 1e-9);
  }
}

// glTF is checked before use: each failure is one line; Assimp's reader, used before, read past
// a buffer view (tests/regressions/gltf-accessor-past-buffer-view.gltf) and, given other content
// under a glTF name, handed it to its other readers (a PLY named .glb hung).
TEST(ReadMesh, BrokenGltfFailsCleanly) {
  TempDir dir;
  const std::string buffer = gltf_buffer();
  const std::string uri = "data:application/octet-stream;base64," + base64(buffer);
  const std::string good = gltf_scene(buffer, uri);
  auto changed = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    const std::size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return s.replace(at, from.size(), to);
  };
  const std::vector<std::pair<std::string, std::string>> io_errors = {
      {"cycle", changed(R"("children":[1])", R"("children":[1,0])")},
      {"version 1", changed(R"("version":"2.0")", R"("version":"1.0")")},
      {"draco",
       changed(R"("scene":0)", R"("scene":0,"extensionsRequired":["KHR_draco_mesh_compression"])")},
      {"stride", changed(R"("byteLength":48})", R"("byteLength":48,"byteStride":4})")},
      {"count", changed(R"("count":4,"type":"VEC3")", R"("count":5,"type":"VEC3")")},
      {"huge count", changed(R"("count":4,"type":"VEC3")", R"("count":1e300,"type":"VEC3")")},
      {"view", changed(R"("byteOffset":60,"byteLength":8)", R"("byteOffset":60,"byteLength":9)")},
      {"buffer", changed(R"("bufferView":2,)", R"("bufferView":7,)")},
      {"mesh", changed(R"("mesh":2)", R"("mesh":-1)")},
      {"type", changed(R"("indices":1})", R"("indices":0})")},
      {"sparse", changed(R"("count":6,)", R"("count":6,"sparse":{},)")},
      {"short data", changed(base64(buffer), base64(buffer.substr(0, 60)))},
      {"not base64", changed(base64(buffer), "@@@@")},
      {"network", changed(uri, "http://example.com/x.bin")},
      {"missing file", changed(uri, "none.bin")},
      {"fifo", changed(uri, "fifo")},
      {"not json", good.substr(0, good.size() / 2)},
      {"deep", std::string(200000, '[') + std::string(200000, ']')},
      {"ply", ply_ascii(octahedron())}};
  ASSERT_EQ(::mkfifo(dir.file("fifo").c_str(), 0600), 0);
  for (const auto& [what, text] : io_errors) {
    write_bytes(dir.file("b.gltf"), text);
    EXPECT_THROW(br::read_mesh(dir.file("b.gltf")), br::IOError) << what;
  }
  write_bytes(dir.file("i.gltf"),
              changed(base64(buffer), base64(buffer.substr(0, 48) + std::string("\x09\x00", 2) +
                                             buffer.substr(50))));
  EXPECT_THROW(br::read_mesh(dir.file("i.gltf")), br::InvalidInputError) << "index 9 of 4 vertices";
  write_bytes(dir.file("p.glb"), ply_ascii(octahedron()));
  EXPECT_THROW(br::read_mesh(dir.file("p.glb")), br::IOError);
  write_bytes(dir.file("p.dae"), ply_ascii(octahedron()));
  EXPECT_THROW(br::read_mesh(dir.file("p.dae")), br::InvalidInputError);
  // A mesh of 349525 triangles from an accessor without data (zeros, as the specification
  // says) placed by 1000 nodes: 350 million triangles from 15 KB. Refused before it is built.
  std::string many = changed(R"({"translation":[0,-20,0],"mesh":2}])", [] {
    std::string nodes = R"({"translation":[0,-20,0],"mesh":2})";
    for (int k = 0; k < 1000; ++k) nodes += R"(,{"mesh":3})";
    return nodes + "]";
  }());
  auto replace = [](std::string& text, const std::string& from, const std::string& to) {
    const std::size_t at = text.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    text.replace(at, from.size(), to);
  };
  std::string scene = R"("scenes":[{"nodes":[0,2,3)";
  for (int k = 0; k < 1000; ++k) {
    scene += ',';
    scene += std::to_string(4 + k);
  }
  replace(many, R"("scenes":[{"nodes":[0,2,3]}])", scene + "]}]");
  replace(many, R"("mode":6}]}])",
          R"("mode":6}]},{"primitives":[{"attributes":{"POSITION":0},"indices":3}]}])");
  replace(many, R"("count":4,"type":"SCALAR"}])",
          R"("count":4,"type":"SCALAR"},{"componentType":5123,"count":1048575,"type":"SCALAR"}])");
  write_bytes(dir.file("many.gltf"), many);
  EXPECT_THROW(br::read_mesh(dir.file("many.gltf")), br::InvalidInputError);
}

// End to end: every kept input that must fail gives exit 2, one line of our own on stderr, and
// no output file, through each command that reads a model.
TEST(Regressions, BadModelsGiveOneLineAndExitTwo) {
  TempDir dir;
  std::size_t tried = 0;
  for (const auto& entry : std::filesystem::directory_iterator(kRegressions)) {
    const std::string in = entry.path().string();
    if (!br::is_model_path(in)) continue;
    bool reads = true;
    try {
      br::read_mesh(in);
    } catch (const br::Error&) {
      reads = false;
    }
    if (reads) continue;
    SCOPED_TRACE(entry.path().filename().string());
    for (const std::vector<std::string>& cmd :
         {std::vector<std::string>{"render", in, "-o", dir.file("n.png"), "--size", "64"},
          {"preview", in, "-o", dir.file("p.png")},
          {"relief", in, "-o", dir.file("r.stl"), "--size", "64"}}) {
      const Measured r = run_measured(cmd, dir.file("err.txt"));
      const std::string err = read_bytes(dir.file("err.txt"));
      EXPECT_EQ(r.exit_code, 2) << cmd[0] << ": " << err;
      EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << cmd[0] << ": " << err;
      EXPECT_EQ(err.rfind("basrelief: ", 0), 0u) << err;
      std::filesystem::remove(dir.file("err.txt"));
      EXPECT_EQ(dir.entries(), 0u) << cmd[0] << " left a file";
      ++tried;
    }
  }
  EXPECT_GE(tried, 18u);
}

// Numbers in text files read as strtod reads them (correctly rounded), on both sides of the
// parser's fast path (15 digits, powers of ten up to 22).
TEST(ReadMesh, NumbersReadAsStrtodReadsThem) {
  const std::vector<std::string> numbers = {"0.1",
                                            "-0",
                                            "+5",
                                            "1E5",
                                            "00012",
                                            ".5",
                                            "5.",
                                            "0.000123",
                                            "123.456e-5",
                                            "-7.25e+2",
                                            "123456789012345",
                                            "1234567890123456",
                                            "9007199254740993",
                                            "0.30000000000000004",
                                            "1e22",
                                            "1e23",
                                            "1e-22",
                                            "1e-23",
                                            "4.9e-324",
                                            "2.2250738585072014e-308",
                                            "1.7976931348623157e308",
                                            "3.141592653589793238462643383279",
                                            "1e0000000000000000001",
                                            "0.0000000000000000000000001"};
  TempDir dir;
  std::string text;
  for (std::size_t i = 0; i < numbers.size(); ++i)
    text += "v " + numbers[i] + " " + std::to_string(i) + " 1\n";
  text += "v 0 0 0\n";
  for (std::size_t i = 0; i < numbers.size(); ++i)
    text += "f " + std::to_string(i + 1) + " " + std::to_string(numbers.size() + 1) + " " +
            std::to_string(i + 2 <= numbers.size() ? i + 2 : 1) + "\n";
  write_bytes(dir.file("n.obj"), text);
  const br::ReliefMesh m = br::read_mesh(dir.file("n.obj"));
  for (std::size_t i = 0; i < numbers.size(); ++i) {
    bool found = false;
    for (Eigen::Index v = 0; v < m.vertices.rows(); ++v)
      if (m.vertices(v, 1) == static_cast<double>(i) && m.vertices(v, 2) == 1) {
        const double want = std::strtod(numbers[i].c_str(), nullptr);
        EXPECT_EQ(std::bit_cast<std::uint64_t>(m.vertices(v, 0)),
                  std::bit_cast<std::uint64_t>(want))
            << numbers[i] << ": " << m.vertices(v, 0) << " against " << want;
        found = true;
      }
    EXPECT_TRUE(found) << numbers[i];
  }
}

// End to end: each kept image that must fail (damage behind a valid header, which OpenCV's
// decoders reported on stderr themselves) gives exit 2 and one line of our own, as the input and
// as the mask, and leaves no output. A TIFF and a PNG cut short too.
TEST(Regressions, BadImagesGiveOneLineAndExitTwo) {
  TempDir dir;
  const std::string good = dir.file("good.png");
  br::save_normal_image(good, br::render_analytic_normals(br::medallion_scene(), 24, 24), 8);
  br::save_normal_image(dir.file("good.tif"),
                        br::render_analytic_normals(br::medallion_scene(), 24, 24), 16);
  for (const char* name : {"good.png", "good.tif"}) {
    const std::string bytes = read_bytes(dir.file(name));
    write_bytes(dir.file(std::string("cut-") + name), bytes.substr(0, bytes.size() * 2 / 3));
  }
  std::vector<std::string> inputs = {dir.file("cut-good.png"), dir.file("cut-good.tif")};
  for (const auto& entry : std::filesystem::directory_iterator(kRegressions))
    if (is_image_path(entry.path().string())) inputs.push_back(entry.path().string());
  std::size_t tried = 0;
  for (const std::string& in : inputs) {
    SCOPED_TRACE(in);
    EXPECT_THROW(br::load_normal_image(in), br::IOError);
    const std::string out = dir.file("out");
    std::filesystem::create_directory(out);
    for (const std::vector<std::string>& cmd :
         {std::vector<std::string>{"relief", in, "-o", out + "/r.stl", "-q"},
          {"relief", good, "--mask", in, "-o", out + "/r.stl", "-q"}}) {
      const Measured r = run_measured(cmd, dir.file("err.txt"));
      const std::string err = read_bytes(dir.file("err.txt"));
      EXPECT_EQ(r.exit_code, 2) << err;
      EXPECT_TRUE(one_line_of_ours(err)) << cmd[1] << " " << cmd[2];
      EXPECT_EQ(err.find("cannot read"), 11u) << err;
      EXPECT_TRUE(std::filesystem::is_empty(out)) << "an output was left";
      ++tried;
    }
  }
  EXPECT_GE(tried, 10u);
}

// End to end, damage anywhere in the data: the command either reads the image (and prints
// nothing with -q) or refuses it with one line of its own; never a line from a codec.
TEST(Images, DamagedImagesPrintNothingButOurOneLine) {
  TempDir dir;
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 24, 20);
  std::mt19937 random(17);
  int refused = 0, read = 0;
  for (const auto& [name, bits] : {std::pair{"n.png", 8}, std::pair{"n16.png", 16},
                                   std::pair{"n.tif", 8}, std::pair{"n16.tif", 16}}) {
    br::save_normal_image(dir.file(name), image, bits);
    const std::string bytes = read_bytes(dir.file(name));
    const bool png = std::string(name).find(".png") != std::string::npos;
    for (int trial = 0; trial < 8; ++trial) {
      std::string damaged = bytes;
      if (png) {
        damaged = damage_png_data(bytes, random, 1 + trial);
      } else {
        for (int k = 0; k <= trial; ++k)  // after the 8-byte header: strips and the directory
          damaged[8 + random() % (damaged.size() - 8)] ^= static_cast<char>(1 + random() % 255);
      }
      const std::string in = dir.file(std::string("d-") + name);
      write_bytes(in, damaged);
      const std::string out = dir.file("r.stl");
      const Measured r =
          run_measured({"relief", in, "-o", out, "--mesh", "full", "-q"}, dir.file("err.txt"));
      const std::string err = read_bytes(dir.file("err.txt"));
      SCOPED_TRACE(std::string(name) + " trial " + std::to_string(trial));
      if (r.exit_code == 0) {
        EXPECT_EQ(err, "");
        ++read;
      } else {
        EXPECT_EQ(r.exit_code, 2) << err;
        EXPECT_TRUE(one_line_of_ours(err));
        ++refused;
      }
      std::filesystem::remove(out);
    }
  }
  EXPECT_GT(refused, 8);
  std::printf("damaged images: %d refused, %d read\n", refused, read);
}

// Issue 9: no input of a few KB and no option value makes a run take more than 10 s of CPU or
// a gigabyte of memory (beyond what the image it describes needs: these describe at most 200k
// pixels). Each case once ran for minutes or took gigabytes, or is its neighbour; the outcome is
// a relief (0) or a refusal (2), never a crash. 10 s is a bound on runaway work, not a speed goal:
// every case takes well under a second here.
TEST(Robustness, SmallInputsAndExtremeOptionValuesStayBounded) {
  TempDir dir;
  const std::string small = dir.file("small.png"), strip = dir.file("strip.png"),
                    octa = dir.file("octa.obj");
  br::save_normal_image(small, br::render_analytic_normals(br::medallion_scene(), 64, 64), 8);
  br::save_normal_image(strip, br::render_analytic_normals(br::elliptic_bump(), 2, 100000), 8);
  write_bytes(octa, obj(octahedron()));
  const std::string out = dir.file("r.stl");
  auto relief = [&](const std::string& in, std::vector<std::string> extra) {
    std::vector<std::string> cmd = {"relief", in, "-o", out, "-q"};
    cmd.insert(cmd.end(), extra.begin(), extra.end());
    return cmd;
  };
  const std::vector<std::vector<std::string>> cases = {
      // 2 x 100000: minutes in the CVT's nearest-site search before it started each row from
      // the row above (the command's default mesh is the error-driven one: ask for adaptive).
      relief(strip, {"--mesh", "adaptive"}),
      relief(strip, {}),
      relief(strip, {"--mesh", "error", "--triangles", "150000"}),
      relief(small, {"--mesh", "error", "--triangles", "1000000"}),  // more than the grid has
      relief(small, {"--mesh", "error", "--max-error", "1e-300"}),
      relief(small, {"--mesh", "adaptive", "--triangles", "7938"}),  // all of the grid
      relief(small, {"--triangles", "100000000"}),
      relief(small, {"--density-scale", "1e6"}),  // 10+ GB before
      relief(small, {"--density-scale", "inf"}),
      relief(small, {"--density-scale", "1e-300"}),
      relief(small, {"--k", "1/1000"}),
      relief(small, {"--k", "1000"}),
      relief(small, {"--k", "1/2,5/9,5/7,1,3/2,2,5/2,3"}),
      relief(small, {"--cvt-iterations", "1000000"}),
      relief(small, {"--beta", "1e300"}),
      relief(small, {"--beta", "1e-300"}),
      relief(small, {"--delta", "1e300"}),
      relief(small, {"--max-slope", "1e300"}),
      relief(small, {"--max-slope", "1e-300"}),
      relief(small, {"--height", "1e308"}),  // an STL of infinite coordinates before
      relief(small, {"--height", "1e-300"}),
      relief(small, {"--width-mm", "1e300", "--solid"}),
      relief(small, {"--solid", "--base", "1e300"}),
      relief(small, {"--canny-low", "1e300", "--canny-high", "1e301"}),
      relief(small, {"--max-pixels", "1"}),
      relief(octa, {"--size", "100000"}),
      relief(octa, {"--size", "1"}),
      {"render", octa, "-o", dir.file("n.png"), "--size", "100000"},
      {"render", octa, "-o", dir.file("n.png"), "--elevation", "1e300"},
      {"preview", octa, "-o", dir.file("p.png"), "--size", "100000"},
  };
  for (const std::vector<std::string>& cmd : cases) {
    std::string line;
    for (const std::string& a : cmd)
      line += (a.rfind(dir.path().string(), 0) == 0 ? "FILE" : a) + " ";
    SCOPED_TRACE(line);
    const Measured r = run_measured(cmd, dir.file("err.txt"));
    const std::string err = read_bytes(dir.file("err.txt"));
    EXPECT_TRUE(r.exit_code == 0 || r.exit_code == 2) << r.exit_code << ": " << err;
    EXPECT_LT(r.cpu_seconds, 10.0);
    EXPECT_LT(r.peak_mb, 1024.0);
    if (r.exit_code == 2) {
      EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    }
  }
}
