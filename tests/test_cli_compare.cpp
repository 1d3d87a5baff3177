// End-to-end: `basrelief compare`, both forms, as a user runs them.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>

#include "basrelief/export.h"
#include "basrelief/io.h"
#include "basrelief/metrics.h"
#include "test_helpers.h"

namespace br = basrelief;
using br::testing::TempDir;

namespace {

struct CompareRun {
  int exit_code = -1;
  std::string out, err;
};

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

CompareRun run_cli(const std::string& args, const TempDir& logs) {
  const std::string out = logs.file("stdout.txt"), err = logs.file("stderr.txt");
  const int status = std::system(
      (br::testing::cli_command(BASRELIEF_CLI) + " " + args + " > " + out + " 2> " + err).c_str());
  CompareRun r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  std::filesystem::remove(out);
  std::filesystem::remove(err);
  return r;
}

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

// The number printed after `label` on the first line of `text` that starts with it (spaces
// before the label allowed).
double printed(const std::string& text, const std::string& label) {
  std::smatch m;
  const std::regex re("\\n\\s*" + label + "\\s+([-+0-9.eE]+)");
  const std::string padded = "\n" + text;
  if (!std::regex_search(padded, m, re)) return std::nan("");
  return std::stod(m[1]);
}

// A plaque of n x n quads with a bump, and the same shifted along z by `shift`.
br::ReliefMesh bump(int n, double shift = 0) {
  br::ReliefMesh m;
  m.vertices.resize((n + 1) * (n + 1), 3);
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      const double r2 = (i - n / 2.0) * (i - n / 2.0) + (j - n / 2.0) * (j - n / 2.0);
      m.vertices.row(j * (n + 1) + i) << i, j, 4 * std::exp(-r2 / 10) + shift;
    }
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

}  // namespace

TEST(CliCompare, AMeshAgainstItselfAndAgainstAShiftedCopy) {
  TempDir dir, logs;
  br::write_mesh(dir.file("a.ply"), bump(20));
  br::write_mesh(dir.file("b.stl"), bump(20, 0.25));
  CompareRun same = run_cli(
      "compare " + dir.file("a.ply") + " " + dir.file("a.ply") + " --json " + dir.file("same.json"),
      logs);
  ASSERT_EQ(same.exit_code, 0) << same.err;
  EXPECT_EQ(read_json(dir.file("same.json"))["forward"]["max"].get<double>(), 0.0);

  const CompareRun r = run_cli("compare " + dir.file("a.ply") + " " + dir.file("b.stl") +
                                   " --json " + dir.file("d.json") + " --heatmap " +
                                   dir.file("d.png") + " --colored " + dir.file("c.ply"),
                               logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json d = read_json(dir.file("d.json"));
  EXPECT_EQ(d["kind"], "surface_distance");
  const double max = d["forward"]["max"].get<double>();
  EXPECT_NEAR(max, 0.25, 1e-6);  // the flat ground: straight down (float coordinates)
  EXPECT_LT(d["forward"]["mean"].get<double>(), 0.25);  // the bump's slopes are nearer
  const double diagonal = d["forward"]["reference_diagonal"].get<double>();
  EXPECT_NEAR(diagonal, std::sqrt(20.0 * 20 * 2 + 4.0 * 4), 1e-4);
  EXPECT_NEAR(d["forward"]["max_relative"].get<double>(), max / diagonal, 1e-12);
  // The text says the same, and the heat map's scale tops out at the printed max.
  EXPECT_NEAR(printed(r.out, "max"), max, 1e-6 * max);
  EXPECT_NEAR(printed(r.out, "rms"), d["forward"]["rms"].get<double>(), 1e-5);
  EXPECT_EQ(d["heatmap"]["scale_max"].get<double>(), max);
  EXPECT_EQ(d["colored"]["scale_max"].get<double>(), max);
  EXPECT_TRUE(std::filesystem::exists(dir.file("d.png")));
  EXPECT_NE(slurp(dir.file("c.ply")).find("property uchar red"), std::string::npos);
  EXPECT_EQ(br::read_mesh(dir.file("c.ply")).triangles.rows(), 800);
  EXPECT_FALSE(d.contains("hausdorff"));
}

TEST(CliCompare, SymmetricIsTheLargerOfTheTwoDirections) {
  TempDir dir, logs;
  br::ReliefMesh small = bump(10), large = bump(10);
  large.vertices.col(0) *= 3;  // the same plane, three times as wide
  small.vertices.col(2).setZero();
  large.vertices.col(2).setZero();
  br::write_mesh(dir.file("small.obj"), small);
  br::write_mesh(dir.file("large.obj"), large);
  const CompareRun r = run_cli("compare " + dir.file("small.obj") + " " + dir.file("large.obj") +
                                   " --symmetric --json " + dir.file("s.json"),
                               logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json s = read_json(dir.file("s.json"));
  EXPECT_NEAR(s["forward"]["max"].get<double>(), 0.0, 1e-9);
  EXPECT_NEAR(s["backward"]["max"].get<double>(), 20.0, 1e-9);  // x = 30 to x = 10
  EXPECT_EQ(s["hausdorff"]["max"].get<double>(),
            std::max(s["forward"]["max"].get<double>(), s["backward"]["max"].get<double>()));
  EXPECT_NE(r.out.find("two-sided Hausdorff distance: max 20"), std::string::npos) << r.out;
}

TEST(CliCompare, TheAppearanceErrorOfAWrittenReliefIsTheOneItsReportStates) {
  TempDir dir, logs;
  const std::string normals = BASRELIEF_EXAMPLE;
  const CompareRun made = run_cli("relief " + normals + " -o " + dir.file("r.stl") +
                                      " --width-mm 80 --height 4 --solid -q --no-compare-full "
                                      "--report " +
                                      dir.file("r.json"),
                                  logs);
  ASSERT_EQ(made.exit_code, 0) << made.err;
  const nlohmann::json report = read_json(dir.file("r.json"));
  ASSERT_TRUE(report.contains("appearance_error"));
  const double stated = report["appearance_error"]["mean"].get<double>();

  const CompareRun r = run_cli("compare " + dir.file("r.stl") + " --normals " + normals +
                                   " --report " + dir.file("r.json") + " --json " +
                                   dir.file("a.json") + " --heatmap " + dir.file("a.png"),
                               logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json a = read_json(dir.file("a.json"));
  EXPECT_EQ(a["kind"], "appearance_error");
  EXPECT_EQ(a["frame"]["from"], "report");
  EXPECT_EQ(a["pixels"], report["appearance_error"]["pixels"]);
  EXPECT_NEAR(a["mean"].get<double>(), stated, 1e-3);  // the STL's float coordinates
  EXPECT_NEAR(a["p95"].get<double>(), report["appearance_error"]["p95"].get<double>(), 1e-2);
  EXPECT_NEAR(printed(r.out, "mean"), a["mean"].get<double>(), 1e-3 * stated);
  EXPECT_EQ(a["heatmap"]["scale_max"].get<double>(), a["max"].get<double>());
  EXPECT_TRUE(std::filesystem::exists(dir.file("a.png")));

  // Without the report, the frame is fitted: x, y exactly, heights only up to the --height
  // factor, which --fit-height then estimates.
  const CompareRun fitted = run_cli("compare " + dir.file("r.stl") + " --normals " + normals +
                                        " --fit-height --json " + dir.file("f.json"),
                                    logs);
  ASSERT_EQ(fitted.exit_code, 0) << fitted.err;
  const nlohmann::json f = read_json(dir.file("f.json"));
  EXPECT_EQ(f["frame"]["from"], "fitted");
  EXPECT_NEAR(f["frame"]["xy_scale"].get<double>(), report["heights"]["xy_scale"].get<double>(),
              1e-6);
}

TEST(CliCompare, AReliefWrittenWithAWidthOnlyNeedsNoReport) {
  TempDir dir, logs;
  const std::string normals = BASRELIEF_EXAMPLE;
  ASSERT_EQ(
      run_cli("relief " + normals + " -o " + dir.file("r.ply") +
                  " --width-mm 60 --cutout -q --no-compare-full --report " + dir.file("r.json"),
              logs)
          .exit_code,
      0);
  const CompareRun r = run_cli(
      "compare " + dir.file("r.ply") + " --normals " + normals + " --json " + dir.file("a.json"),
      logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("no --report"), std::string::npos);  // says what it assumed
  EXPECT_NEAR(read_json(dir.file("a.json"))["mean"].get<double>(),
              read_json(dir.file("r.json"))["appearance_error"]["mean"].get<double>(), 1e-3);
}

TEST(CliCompare, BadInputIsRefusedWithExitCodeTwoAndNoOutput) {
  TempDir dir, logs;
  br::write_mesh(dir.file("a.ply"), bump(6));
  const std::string a = dir.file("a.ply"), normals = BASRELIEF_EXAMPLE;
  const std::string out = " --json " + dir.file("out.json");
  const std::pair<std::string, std::string> cases[] = {
      {"compare " + a + " " + dir.file("missing.ply") + out, "missing.ply"},
      {"compare " + a + out, "REFERENCE"},
      {"compare " + a + " " + a + " --normals " + normals + out, "not both"},
      {"compare " + a + " --normals " + normals + " --symmetric" + out, "--symmetric"},
      {"compare " + a + " " + a + " --mask m.png" + out, "--normals"},
      {"compare " + a + " " + a + " --heatmap " + dir.file("h.jpg"), ".png"},
      {"compare " + a + " " + a + " --colored " + dir.file("c.stl"), ".ply"},
      {"compare " + a + " " + a + " --json " + dir.path().string() + "/no/such/folder/x.json",
       "does not exist"},
      {"compare " + a + " " + a + " --json " + a, "overwrite"},
      {"compare " + a + " --normals " + dir.file("missing.png") + out, "missing.png"},
      // A mesh that is not a relief of this image: no scale puts it over the pixel grid.
      {"compare " + a + " --normals " + normals + out, "pixel grid"},
  };
  for (const auto& [args, says] : cases) {
    const CompareRun r = run_cli(args, logs);
    EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.err;
    EXPECT_NE(r.err.find(says), std::string::npos) << args << "\n" << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
  // A report of another image.
  nlohmann::json other = {{"schema", "basrelief-report"},
                          {"input", {{"width", 7}, {"height", 7}, {"normal_y", "up"}}},
                          {"heights", {{"xy_scale", 1.0}, {"z_scale", 1.0}}}};
  std::ofstream(dir.file("other.json")) << other.dump();
  const CompareRun r = run_cli(
      "compare " + a + " --normals " + normals + " --report " + dir.file("other.json") + out, logs);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("7 x 7"), std::string::npos) << r.err;
  std::ofstream(dir.file("junk.json")) << "{not json";
  EXPECT_EQ(
      run_cli("compare " + a + " --normals " + normals + " --report " + dir.file("junk.json") + out,
              logs)
          .exit_code,
      2);
  EXPECT_FALSE(std::filesystem::exists(dir.file("out.json")));
}
