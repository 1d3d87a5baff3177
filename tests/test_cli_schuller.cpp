// End-to-end: `basrelief relief MODEL --method schuller2014`.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "basrelief/export.h"
#include "basrelief/geometry.h"
#include "basrelief/io.h"
#include "basrelief/render.h"
#include "test_helpers.h"

namespace br = basrelief;
using br::testing::TempDir;

namespace {

br::testing::CliRun relief(const std::string& args, const TempDir& logs) {
  return br::testing::run_cli(BASRELIEF_CLI, "relief " + args, logs);
}

// A small model: a sphere in front of a slab, so that the view sees an occlusion.
std::string write_model(const TempDir& dir) {
  br::ReliefMesh sphere = br::uv_sphere(24, 12), slab = br::uv_sphere(24, 12);
  slab.vertices.col(0) *= 3;
  slab.vertices.col(1) *= 3;
  slab.vertices.col(2) *= 0.3;
  slab.vertices.col(2).array() -= 2;
  br::ReliefMesh m;
  m.vertices.resize(sphere.vertices.rows() * 2, 3);
  m.vertices << sphere.vertices, slab.vertices;
  m.triangles.resize(sphere.triangles.rows() * 2, 3);
  m.triangles << sphere.triangles,
      slab.triangles.array() + static_cast<int>(sphere.vertices.rows());
  const std::string path = dir.file("model.obj");
  std::ofstream out(path);
  br::write_mesh(out, m, br::MeshFormat::Obj);
  return path;
}

}  // namespace

TEST(CliSchuller2014, ModelToAValidStlOfTheRequestedSize) {
  TempDir out, logs;
  const std::string model = write_model(out);
  const br::testing::CliRun r =
      relief(model + " --method schuller2014 --size 128 -q --width-mm 50 --height 3 -o " +
                 out.file("r.stl") + " --report " + out.file("r.json"),
             logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // Binary STL: 80-byte header, a count, 50 bytes a triangle.
  const auto size = std::filesystem::file_size(out.file("r.stl"));
  std::ifstream stl(out.file("r.stl"), std::ios::binary);
  char header[80];
  std::uint32_t count = 0;
  stl.read(header, 80);
  stl.read(reinterpret_cast<char*>(&count), 4);
  ASSERT_GT(count, 100u);
  EXPECT_EQ(size, 84u + 50u * count);
  const br::ReliefMesh mesh = br::read_mesh(out.file("r.stl"));
  const Eigen::RowVector3d lo = mesh.vertices.colwise().minCoeff(),
                           hi = mesh.vertices.colwise().maxCoeff();
  EXPECT_NEAR(hi.x() - lo.x(), 50, 1e-3);
  EXPECT_NEAR(hi.z() - lo.z(), 3, 1e-3);
  std::ifstream json(out.file("r.json"));
  const nlohmann::json report = nlohmann::json::parse(json);
  EXPECT_EQ(report["method"]["name"], "schuller2014");
}

TEST(CliSchuller2014, ANormalImageIsRefusedWithOneLineAndExit2) {
  TempDir out, logs;
  const br::testing::CliRun r = relief(
      std::string(BASRELIEF_EXAMPLE) + " --method schuller2014 -o " + out.file("r.stl"), logs);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("3D model"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out.file("r.stl")));
}
