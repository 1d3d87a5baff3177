// End-to-end: the basrelief command as a user runs it.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <tuple>

#include "basrelief/export.h"
#include "basrelief/geometry.h"
#include "basrelief/io.h"
#include "basrelief/render.h"
#include "test_helpers.h"

namespace br = basrelief;
using br::testing::TempDir;

namespace {

using br::testing::CliRun;

CliRun run(const std::string& args, const TempDir& logs) {
  return br::testing::run_cli(BASRELIEF_CLI, args, logs);
}

CliRun relief(const std::string& args, const TempDir& logs) { return run("relief " + args, logs); }

std::size_t lines(const std::string& s) {
  return static_cast<std::size_t>(std::count(s.begin(), s.end(), '\n'));
}

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

}  // namespace

TEST(Cli, ExampleBecomesAPrintableSolidWithReport) {
  TempDir out, logs;
  const CliRun r = relief(
      std::string(BASRELIEF_EXAMPLE) + " -o " + out.file("m.stl") +
          " --mesh full --width-mm 80 --height 4 --solid --base 2 --heightmap " +
          out.file("h.png") + " --preview " + out.file("p.png") + " --report " + out.file("r.json"),
      logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json report = read_json(out.file("r.json"));
  EXPECT_EQ(report["input"]["width"], 256);
  EXPECT_EQ(report["mesh"]["vertices"], 256 * 256);
  EXPECT_EQ(report["mesh"]["facets"], 2 * 255 * 255);
  EXPECT_NEAR(report["heights"]["max"].get<double>(), 4.0, 1e-9);
  EXPECT_EQ(report["heights"]["units"], "mm");
  for (const char* stage : {"load", "mesh", "assemble", "factor", "solve", "write", "total"})
    EXPECT_TRUE(report["seconds"].contains(stage)) << stage;
  EXPECT_EQ(report["bytes_written"]["mesh"].get<std::size_t>(),
            std::filesystem::file_size(out.file("m.stl")));

  const br::ReliefMesh solid = br::read_mesh(out.file("m.stl"));
  EXPECT_TRUE(br::count_edge_uses(solid.triangles).closed_manifold());
  EXPECT_NEAR(solid.vertices.col(0).maxCoeff() - solid.vertices.col(0).minCoeff(), 80.0, 1e-4);
  EXPECT_NEAR(solid.vertices.col(2).maxCoeff(), 4.0, 1e-5);
  EXPECT_NEAR(solid.vertices.col(2).minCoeff(), -2.0, 1e-5);
  EXPECT_EQ(cv::imread(out.file("h.png"), cv::IMREAD_UNCHANGED).type(), CV_16UC1);
  EXPECT_EQ(cv::imread(out.file("p.png"), cv::IMREAD_UNCHANGED).cols, 256);
}

TEST(Cli, SaysWhatItDecidedAboutYAndStaysQuietWhenAsked) {
  TempDir out, logs;
  const br::NormalImage image = br::render_analytic_normals(br::elliptic_bump(), 96, 96);
  br::NormalImage directx = image;
  for (auto& n : directx.normals) n.y() = -n.y();
  br::save_normal_image(out.file("dx.png"), directx, 16);
  CliRun r = relief(
      out.file("dx.png") + " -o " + out.file("m.ply") + " --report " + out.file("r.json"), logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("normal y: auto: down"), std::string::npos) << r.err;
  EXPECT_EQ(read_json(out.file("r.json"))["input"]["normal_y"], "down");
  r = relief(out.file("dx.png") + " -o " + out.file("m.obj") + " --quiet", logs);
  ASSERT_EQ(r.exit_code, 0);
  EXPECT_EQ(r.err, "");
  r = relief(out.file("dx.png") + " -o " + out.file("m.obj") + " --normal-y up --quiet --report " +
                 out.file("r.json"),
             logs);
  EXPECT_EQ(read_json(out.file("r.json"))["input"]["normal_y"], "up");
}

TEST(Cli, DiagonalAndEnergyOptionsReachTheSolver) {
  TempDir out, logs;
  std::vector<double> tops;
  for (const char* opts : {"--energy paper --diagonal rising", "--energy paper --diagonal falling",
                           "--energy gradient --diagonal rising"}) {
    const CliRun r = relief(std::string(BASRELIEF_EXAMPLE) + " -o " + out.file("m.ply") +
                                " -q --mesh full " + opts + " --report " + out.file("r.json"),
                            logs);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    tops.push_back(read_json(out.file("r.json"))["heights"]["max"].get<double>());
  }
  EXPECT_NE(tops[0], tops[1]);
  EXPECT_NE(tops[0], tops[2]);
}

// Every bad input: exit code 2, one line on stderr, and nothing written.
TEST(Cli, BadInputGetsOneLineExitTwoAndNoOutput) {
  TempDir in, logs;
  const std::string good = in.file("good.png");
  br::save_normal_image(good, br::render_analytic_normals(br::spherical_cap(), 64, 64), 16);
  std::ofstream(in.file("empty.png")).close();
  std::ofstream(in.file("text.png")) << "not an image\n";
  {
    std::ifstream g(good, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(g)), std::istreambuf_iterator<char>());
    std::ofstream(in.file("truncated.png"), std::ios::binary) << bytes.substr(0, bytes.size() / 3);
  }
  cv::imwrite(in.file("grey.png"), cv::Mat(16, 16, CV_8UC1, cv::Scalar(90)));
  br::testing::write_grey_alpha_png(in.file("grey-alpha.png"), 16, 16);
  cv::imwrite(in.file("black.png"), cv::Mat(16, 16, CV_8UC3, cv::Scalar(0, 0, 0)));
  ::setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 0);
  cv::Mat nan_image(16, 16, CV_32FC3, cv::Scalar(0.5, 0.5, 1.0));
  nan_image.at<cv::Vec3f>(4, 4)[0] = std::numeric_limits<float>::quiet_NaN();
  cv::imwrite(in.file("nan.exr"), nan_image);
  cv::imwrite(in.file("mask-small.png"), cv::Mat(8, 8, CV_8UC1, cv::Scalar(255)));

  TempDir out;
  const std::string o = " -o " + out.file("out.stl");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"missing file", in.file("missing.png") + o},
      {"empty file", in.file("empty.png") + o},
      {"not an image", in.file("text.png") + o},
      {"truncated PNG", in.file("truncated.png") + o},
      {"1 channel", in.file("grey.png") + o},
      {"2 channels", in.file("grey-alpha.png") + o},
      {"all background", in.file("black.png") + o},
      {"NaN in EXR", in.file("nan.exr") + o},
      {"too many pixels", good + o + " --max-pixels 1000"},
      {"more memory than allowed", good + o + " --mesh full --max-memory 1M"},
      {"bad memory size", good + o + " --max-memory lots"},
      {"mask of another size", good + o + " --mask " + in.file("mask-small.png")},
      {"missing mask", good + o + " --mask " + in.file("nope.png")},
      {"output folder missing", good + " -o " + out.file("nowhere/out.stl")},
      {"unknown output extension", good + " -o " + out.file("out.xyz")},
      {"output without extension", good + " -o " + out.file("out")},
      {"heightmap not PNG", good + o + " --heightmap " + out.file("h.jpg")},
      {"base without solid", good + o + " --base 2"},
      {"negative height", good + o + " --height -1"},
      {"zero width", good + o + " --width-mm 0"},
      {"negative beta", good + o + " --beta -0.5"},
      {"bad normal-y", good + o + " --normal-y sideways"},
      {"unknown option", good + o + " --frobnicate"},
      {"missing output", good},
      {"input is a folder", in.path().string() + o},
      {"output overwrites input", good + " -o " + good + " --heightmap " + good},
      {"bad k", good + o + " --k 5/0"},
      {"k not a number", good + o + " --k fast"},
      {"triangles with full mesh", good + o + " --mesh full --triangles 1000"},
      {"picture not PNG", good + o + " --save-triangulation " + out.file("t.jpg")},
  };
  for (const auto& [what, args] : cases) {
    const CliRun r = relief(args, logs);
    EXPECT_EQ(r.exit_code, 2) << what << ": " << r.err;
    EXPECT_EQ(lines(r.err), 1u) << what << ": " << r.err;
    EXPECT_EQ(r.err.rfind("basrelief: ", 0), 0u) << what << ": " << r.err;
    EXPECT_EQ(r.err.find("subcommand"), std::string::npos) << what << ": " << r.err;
    EXPECT_EQ(out.entries(), 0u) << what << " left a file behind";
  }
}

// Issue 14: a relief estimated not to fit is refused before it is built, saying how much it needs;
// the same image passes with the memory it needs.
TEST(Cli, ReliefThatDoesNotFitIsRefusedWithTheEstimate) {
  TempDir in, out, logs;
  const std::string good = in.file("good.png");
  br::save_normal_image(good, br::render_analytic_normals(br::spherical_cap(), 64, 64), 16);
  for (const char* mode : {"full", "error --triangles 2000", "adaptive"}) {
    const CliRun refused =
        relief(good + " -o " + out.file("a.stl") + " --mesh " + mode + " --max-memory 4M -q", logs);
    EXPECT_EQ(refused.exit_code, 2) << mode << ": " << refused.err;
    EXPECT_EQ(lines(refused.err), 1u) << refused.err;
    EXPECT_NE(refused.err.find("64 x 64 image needs about"), std::string::npos) << refused.err;
    EXPECT_NE(refused.err.find("(--max-memory)"), std::string::npos) << refused.err;
    EXPECT_EQ(out.entries(), 0u) << mode;
    const CliRun accepted =
        relief(good + " -o " + out.file("a.stl") + " --mesh " + mode + " --max-memory 1G -q", logs);
    EXPECT_EQ(accepted.exit_code, 0) << mode << ": " << accepted.err;
    std::filesystem::remove(out.file("a.stl"));
  }
}

std::string file_bytes(const std::string& path);

// Issue 14: the full-resolution solve runs its rows, products and multigrid levels in parallel
// with fixed partitions and no floating-point reductions across threads, so one thread and two
// give the same file, byte for byte (OBJ: shortest round-trip doubles). Large enough for
// multigrid, for the parallel loops (kParallelMin) on two levels, and for several blocks of the
// parallel Galerkin product.
TEST(Cli, FullResolutionFilesAreTheSameWithOneAndTwoThreads) {
  TempDir in, out, logs;
  const std::string image = in.file("cap.png");
  br::save_normal_image(image, br::render_analytic_normals(br::spherical_cap(0.45, 0.4), 520, 500),
                        16);
  const char* previous = std::getenv("OMP_NUM_THREADS");
  const std::string saved = previous ? previous : "";
  for (const char* mode : {"full", "error --triangles 4000"}) {
    std::string files[2];
    for (int threads = 1; threads <= 2; ++threads) {
      ::setenv("OMP_NUM_THREADS", std::to_string(threads).c_str(), 1);
      const std::string path = out.file(threads == 1 ? "t1.obj" : "t2.obj");
      const CliRun r = relief(image + " -o " + path + " --mesh " + mode + " -q", logs);
      ASSERT_EQ(r.exit_code, 0) << r.err;
      files[threads - 1] = file_bytes(path);
    }
    EXPECT_FALSE(files[0].empty());
    EXPECT_TRUE(files[0] == files[1]) << mode;
  }
  if (previous)
    ::setenv("OMP_NUM_THREADS", saved.c_str(), 1);
  else
    ::unsetenv("OMP_NUM_THREADS");
}

std::string file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST(Cli, EndsWithOneLinePerFileWritten) {
  TempDir out, logs;
  const CliRun r = relief(std::string(BASRELIEF_EXAMPLE) + " -o " + out.file("m.stl") +
                              " --k 1/2,5/9 --width-mm 80 --height 4 --heightmap " +
                              out.file("h.png") + " --report " + out.file("r.json"),
                          logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* suffix : {"-k1_2", "-k5_9"}) {
    const nlohmann::json report = read_json(out.file(std::string("r") + suffix + ".json"));
    // The mesh's line names its path, its triangles (as the report counts them), its size and
    // height in the output units, and its error against full resolution (the report has one).
    const std::string line = "wrote " + out.file(std::string("m") + suffix + ".stl") + ": " +
                             std::to_string(report["mesh"]["facets"].get<long>()) +
                             " triangles, 80 x ";
    EXPECT_NE(r.err.find(line), std::string::npos) << line << "\n" << r.err;
    EXPECT_NE(r.err.find("relief height 4 mm, max error vs full resolution"), std::string::npos)
        << r.err;
    for (const char* other : {"h", "r"}) {
      const std::string name =
          out.file(std::string(other) + suffix) + (other[0] == 'h' ? ".png" : ".json");
      EXPECT_NE(r.err.find("wrote " + name + "\n"), std::string::npos) << name << "\n" << r.err;
    }
  }
  // + the background and y notes
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 2 + 6) << r.err;
}

TEST(Cli, StlAnd3mfAreInMillimetresByDefault) {
  // A 256 px example taken 1:1 made a 255 mm plaque that PrusaSlicer refused ("could not fit").
  TempDir out, logs;
  const auto x_extent = [](const br::ReliefMesh& m) {
    return m.vertices.col(0).maxCoeff() - m.vertices.col(0).minCoeff();
  };
  for (const auto& [name, args, extent, units] :
       {std::tuple{"m.stl", "", 100.0, "mm"}, std::tuple{"m.ply", "", 255.0, "px"},
        std::tuple{"p.stl", " --units px", 255.0, "px"},
        std::tuple{"w.ply", " --units mm", 100.0, "mm"}}) {
    SCOPED_TRACE(name);
    const CliRun r = relief(std::string(BASRELIEF_EXAMPLE) + " -o " + out.file(name) + args +
                                " --report " + out.file("r.json"),
                            logs);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NEAR(x_extent(br::read_mesh(out.file(name))), extent, 1e-3 * extent);
    EXPECT_EQ(read_json(out.file("r.json"))["heights"]["units"], units);
    EXPECT_EQ(r.err.find("units: mm, 100 mm wide") != std::string::npos, std::string(units) == "mm")
        << r.err;
  }
  EXPECT_EQ(relief(std::string(BASRELIEF_EXAMPLE) + " -o " + out.file("x.stl") +
                       " --units px --width-mm 50",
                   logs)
                .exit_code,
            2);
}

// The README's printable example as a slicer takes it (Debian's prusa-slicer, when installed):
// read at its size in millimetres, closed, sliced without a warning, as STL and as 3MF.
TEST(Cli, PrusaSlicerSlicesThePrintableExample) {
  if (std::system("command -v prusa-slicer > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "prusa-slicer is not installed";
  TempDir out, logs;
  for (const char* name : {"m.stl", "m.3mf"}) {
    SCOPED_TRACE(name);
    const CliRun r = relief(std::string(BASRELIEF_EXAMPLE) + " -o " + out.file(name) +
                                " --width-mm 80 --height 4 --solid --base 2 -q",
                            logs);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const std::string log = out.file("slicer.txt");
    const std::string info = "prusa-slicer --info " + out.file(name) + " > " + log + " 2>&1";
    ASSERT_EQ(std::system(info.c_str()), 0);
    std::stringstream text;
    text << std::ifstream(log).rdbuf();
    auto value = [&](const std::string& key) {
      const std::size_t at = text.str().find(key + " = ");
      return at == std::string::npos ? -1.0 : std::stod(text.str().substr(at + key.size() + 3));
    };
    EXPECT_NEAR(value("size_x"), 80.0, 1e-3) << text.str();
    EXPECT_NEAR(value("size_z"), 6.0, 1e-3) << text.str();  // relief 4 + base 2
    EXPECT_NE(text.str().find("manifold = yes"), std::string::npos) << text.str();
    const std::string slice = "prusa-slicer --export-gcode " + out.file(name) + " --output " +
                              out.file("m.gcode") + " > " + log + " 2>&1";
    ASSERT_EQ(std::system(slice.c_str()), 0);
    std::stringstream sliced;
    sliced << std::ifstream(log).rdbuf();
    // What the slicer tells its user; its timestamped internal log lines ("[2026-...] [trace]",
    // and now and then an "[error] Reversing even wall line" of its perimeter generator, with the
    // same mesh) are not messages about the model.
    std::string said, line;
    while (std::getline(sliced, line))
      if (line.rfind("[20", 0) != 0) said += line + "\n";
    std::transform(said.begin(), said.end(), said.begin(), ::tolower);
    EXPECT_EQ(said.find("warning"), std::string::npos) << sliced.str();
    EXPECT_EQ(said.find("error"), std::string::npos) << sliced.str();
    EXPECT_NE(said.find("slicing result exported"), std::string::npos) << sliced.str();
    EXPECT_GT(std::filesystem::file_size(out.file("m.gcode")), 100000u);
    std::filesystem::remove(out.file("m.gcode"));
  }
}

TEST(Cli, HeightmapSaysItsZRangeInTheOutputUnits) {
  TempDir out, logs;
  const CliRun r = relief(std::string(BASRELIEF_EXAMPLE) + " -o " + out.file("m.stl") +
                              " --mesh full --width-mm 80 --height 4 --heightmap " +
                              out.file("h.png") + " --report " + out.file("r.json") + " -q",
                          logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // The PNG's tEXt chunks: keyword, NUL, text.
  std::stringstream file;
  file << std::ifstream(out.file("h.png"), std::ios::binary).rdbuf();
  const std::string png = file.str();  // one copy: str() returns a new string each call
  auto text = [&png](const std::string& key) {
    const std::string tag = "tEXt" + key + std::string(1, '\0');
    const std::size_t at = png.find(tag);
    if (at == std::string::npos || at < 4) return std::string();
    // The chunk's length is the 4 bytes before its type.
    const auto* p = reinterpret_cast<const unsigned char*>(png.data() + at - 4);
    const std::size_t length = (std::size_t{p[0]} << 24) | (p[1] << 16) | (p[2] << 8) | p[3];
    return png.substr(at + tag.size(), length - key.size() - 1);
  };
  EXPECT_EQ(text("basrelief:units"), "mm");
  EXPECT_EQ(text("basrelief:z_black"), "0");
  ASSERT_FALSE(text("basrelief:z_white").empty());
  // The highest pixel: --height on the pixel grid (an adaptive mesh's top vertex need not sit on
  // a pixel centre, and the heightmap samples pixel centres).
  EXPECT_NEAR(std::stod(text("basrelief:z_white")), 4.0, 1e-6);
  EXPECT_NE(text("Comment").find("white = 4 mm"), std::string::npos) << text("Comment");
  const nlohmann::json report = read_json(out.file("r.json"));
  EXPECT_NEAR(report["heightmap"]["z_white"].get<double>(), 4.0, 1e-6);
  EXPECT_EQ(report["heightmap"]["units"], "mm");
}

TEST(Cli, LevelsOfDetailShareTheInputAndShrinkWithK) {
  TempDir out, logs;
  const CliRun r = relief(std::string(BASRELIEF_EXAMPLE) + " -o " + out.file("m.ply") +
                              " -q --k 1/2,5/9,5/7 --report " + out.file("r.json") +
                              " --save-triangulation " + out.file("tri.png") + " --save-features " +
                              out.file("f.png") + " --save-density " + out.file("rho.png"),
                          logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  long previous = 1L << 40;
  for (const char* suffix : {"-k1_2", "-k5_9", "-k5_7"}) {
    ASSERT_TRUE(std::filesystem::exists(out.file(std::string("m") + suffix + ".ply"))) << suffix;
    ASSERT_TRUE(std::filesystem::exists(out.file(std::string("tri") + suffix + ".png"))) << suffix;
    ASSERT_TRUE(std::filesystem::exists(out.file(std::string("rho") + suffix + ".png"))) << suffix;
    const nlohmann::json report = read_json(out.file(std::string("r") + suffix + ".json"));
    const long facets = report["mesh"]["facets"].get<long>();
    EXPECT_LT(facets, previous) << suffix;
    previous = facets;
    EXPECT_EQ(report["mesh"]["mode"], "adaptive");
    EXPECT_GT(report["features"]["pixels"].get<long>(), 0);
    EXPECT_LT(report["mesh"]["facet_ratio"].get<double>(), 1.0);
    for (const char* stage : {"features", "distance", "cvt", "delaunay", "solve", "write", "total"})
      EXPECT_TRUE(report["seconds"].contains(stage)) << stage;
  }
  EXPECT_TRUE(std::filesystem::exists(out.file("f.png")));
  EXPECT_FALSE(std::filesystem::exists(out.file("m.ply")));
}

TEST(Cli, TriangleBudgetLandsWithinFivePercent) {
  TempDir out, logs;
  for (long target : {20000L, 60000L}) {
    const CliRun r = relief(std::string(BASRELIEF_EXAMPLE) + " -o " + out.file("m.stl") +
                                " -q --mesh adaptive --triangles " + std::to_string(target) +
                                " --report " + out.file("r.json"),
                            logs);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const long facets = read_json(out.file("r.json"))["mesh"]["facets"].get<long>();
    EXPECT_NEAR(static_cast<double>(facets), static_cast<double>(target), 0.05 * target);
    EXPECT_EQ(br::read_mesh(out.file("m.stl")).triangles.rows(), facets);
  }
}

TEST(Cli, SameSeedGivesByteIdenticalOutput) {
  TempDir out, logs;
  for (const char* name : {"a.stl", "b.stl"})
    ASSERT_EQ(
        relief(std::string(BASRELIEF_EXAMPLE) + " -o " + out.file(name) + " -q --seed 3", logs)
            .exit_code,
        0);
  ASSERT_EQ(
      relief(std::string(BASRELIEF_EXAMPLE) + " -o " + out.file("c.stl") + " -q --seed 4", logs)
          .exit_code,
      0);
  EXPECT_EQ(file_bytes(out.file("a.stl")), file_bytes(out.file("b.stl")));
  EXPECT_NE(file_bytes(out.file("a.stl")), file_bytes(out.file("c.stl")));
}

TEST(Cli, RendersAModelAndBuildsItsRelief) {
  TempDir out, logs;
  // A closed octahedron written by the test.
  std::ofstream(out.file("octa.obj"))
      << "v 1 0 0\nv -1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nv 0 0 -1\n"
         "f 1 3 5\nf 3 2 5\nf 2 4 5\nf 4 1 5\nf 3 1 6\nf 2 3 6\nf 4 2 6\nf 1 4 6\n";
  CliRun r = run("render " + out.file("octa.obj") + " -o " + out.file("n.png") +
                     " --size 64 --mask " + out.file("mask.png") + " --depth " + out.file("d.png"),
                 logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const br::NormalImage image = br::load_normal_image(out.file("n.png"));
  EXPECT_EQ(std::max(image.width, image.height), 64);
  r = relief(out.file("octa.obj") + " --size 64 -o " + out.file("o.ply") + " -q --report " +
                 out.file("r.json"),
             logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(read_json(out.file("r.json"))["input"]["background_from"], "render");
  EXPECT_NE(run("render " + out.file("octa.obj") + " -o " + out.file("n.jpg"), logs).exit_code, 0);
  std::ofstream(out.file("empty.obj")) << "v 0 0 0\n";
  r = run("render " + out.file("empty.obj") + " -o " + out.file("e.png"), logs);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(lines(r.err), 1u) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out.file("e.png")));
}

TEST(Cli, SharedModelToReliefAndPreview) {
  const std::string model = std::string(BASRELIEF_DATA_DIR) + "/models/max-planck-decimated.obj";
  if (!std::filesystem::exists(model)) GTEST_SKIP() << "../shared/data/models is not there";
  TempDir out, logs;
  CliRun r = relief(model + " --view back --size 256 -o " + out.file("r.stl") +
                        " -q --solid --width-mm 60 --height 3 --preview " + out.file("p.png") +
                        " --oblique",
                    logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(br::count_edge_uses(br::read_mesh(out.file("r.stl")).triangles).closed_manifold());
  r = run("preview " + out.file("r.stl") + " -o " + out.file("q.png") + " --size 200", logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const cv::Mat picture = cv::imread(out.file("q.png"), cv::IMREAD_GRAYSCALE);
  EXPECT_EQ(std::max(picture.cols, picture.rows), 200);
  // Shaded, not blank: the relief's pixels span many grey levels.
  double lo = 0, hi = 0;
  cv::minMaxLoc(picture, &lo, &hi);
  EXPECT_GT(hi - lo, 100);
  EXPECT_EQ(run("preview " + out.file("r.stl") + " -o " + out.file("q.png") + " --up 0,0,0", logs)
                .exit_code,
            2);
}

TEST(Cli, ErrorMeshMeetsItsBoundAndReportsIt) {
  TempDir out, logs;
  CliRun r = relief(std::string(BASRELIEF_EXAMPLE) + " -o " + out.file("e.stl") +
                        " -q --mesh error --max-error 0.5% --report " + out.file("r.json"),
                    logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json report = read_json(out.file("r.json"));
  EXPECT_EQ(report["mesh"]["mode"], "error");
  EXPECT_LE(report["mesh"]["max_error_percent_of_height"].get<double>(), 0.5 + 1e-9);
  EXPECT_GT(report["error_vs_full"]["rms"].get<double>(), 0.0);
  EXPECT_LT(report["mesh"]["facet_ratio"].get<double>(), 0.5);
  r = relief(std::string(BASRELIEF_EXAMPLE) + " -o " + out.file("e.stl") +
                 " -q --mesh error --triangles 8000 --report " + out.file("r.json"),
             logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  report = read_json(out.file("r.json"));
  EXPECT_NEAR(report["mesh"]["facets"].get<double>(), 8000, 80);
  // --max-error in output units: with --height 4 (mm), 0.02 mm.
  r = relief(std::string(BASRELIEF_EXAMPLE) + " -o " + out.file("e.stl") +
                 " -q --mesh error --width-mm 80 --height 4 --max-error 0.02 --report " +
                 out.file("r.json"),
             logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  report = read_json(out.file("r.json"));
  EXPECT_LE(report["mesh"]["max_error"].get<double>(), 0.02 + 1e-9);
  EXPECT_NEAR(report["mesh"]["max_error_requested"].get<double>(), 0.02, 1e-9);
  EXPECT_NEAR(report["heights"]["max"].get<double>(), 4.0, 1e-9);
  // The triangulation: data-dependent by default; Delaunay on request, with more triangles for
  // the same bound; only for the error mesh.
  std::map<std::string, long> facets;
  for (const std::string triangulation : {"", "data", "delaunay"}) {
    r = relief(std::string(BASRELIEF_EXAMPLE) + " -o " + out.file("t.stl") +
                   " -q --mesh error --max-error 0.5% --report " + out.file("t.json") +
                   (triangulation.empty() ? "" : " --triangulation " + triangulation),
               logs);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    report = read_json(out.file("t.json"));
    EXPECT_EQ(report["mesh"]["triangulation"],
              triangulation == "delaunay" ? "delaunay" : "data-dependent");
    EXPECT_LE(report["mesh"]["max_error_percent_of_height"].get<double>(), 0.5 + 1e-9);
    facets[triangulation] = report["mesh"]["facets"].get<long>();
  }
  EXPECT_EQ(facets[""], facets["data"]);
  EXPECT_LT(facets["data"], facets["delaunay"]);
  for (const char* args : {" --mesh full --triangulation delaunay", " --triangulation dense"})
    EXPECT_EQ(
        relief(std::string(BASRELIEF_EXAMPLE) + " -o " + out.file("x.stl") + args, logs).exit_code,
        2)
        << args;
  // Without a bound or a budget, error mode keeps 0.2% of the relief's height; and it is the mode
  // of a run that names none.
  for (const char* args : {" --mesh error", ""}) {
    r = relief(std::string(BASRELIEF_EXAMPLE) + " -o " + out.file("d.ply") + args + " --report " +
                   out.file("d.json") + " -q",
               logs);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    report = read_json(out.file("d.json"));
    EXPECT_EQ(report["mesh"]["mode"], "error") << args;
    EXPECT_LE(report["mesh"]["max_error_percent_of_height"].get<double>(), 0.2 + 1e-9) << args;
  }
  // An option only the adaptive mesh uses makes the default adaptive, where --max-error is wrong.
  for (const char* args : {" --max-error 1 --mesh adaptive", " --max-error 1 --k 5/9",
                           " --max-error 1 --density-scale 2"})
    EXPECT_EQ(
        relief(std::string(BASRELIEF_EXAMPLE) + " -o " + out.file("x.stl") + args, logs).exit_code,
        2)
        << args;
  EXPECT_FALSE(std::filesystem::exists(out.file("x.stl")));
}

TEST(Cli, HelpAndVersionExitZero) {
  TempDir logs;
  EXPECT_EQ(run("relief --help", logs).exit_code, 0);
  EXPECT_EQ(run("--version", logs).exit_code, 0);
  EXPECT_EQ(run("", logs).exit_code, 2);
  // Every subcommand has --version and lists the exit codes in its help.
  for (const char* sub : {"", "relief ", "render ", "preview ", "compare "}) {
    const std::string out = logs.file("out.txt");
    EXPECT_EQ(std::system((br::testing::cli_command(BASRELIEF_CLI) + " " + sub + "--version > " +
                           out + " 2>&1")
                              .c_str()),
              0)
        << sub;
    std::stringstream version;
    version << std::ifstream(out).rdbuf();
    EXPECT_EQ(version.str().rfind("basrelief ", 0), 0u) << sub << version.str();
    std::system((br::testing::cli_command(BASRELIEF_CLI) + " " + sub + "--help > " + out).c_str());
    std::stringstream help;
    help << std::ifstream(out).rdbuf();
    EXPECT_NE(help.str().find("Exit codes: 0 done; 2 bad input"), std::string::npos) << sub;
  }
}

// Libraries only some stages use are opened when those stages first call them, not at start-up
// (src/core/deferred_libraries.cpp, and lib3mf in mesh_writer.cpp): glibc's loader says which files
// it loads under LD_DEBUG=files. Run without the test wrapper: valgrind would answer for itself.
TEST(Cli, LoadsTheLibrariesOfFewStagesOnlyWhenTheyRun) {
  if (!BASRELIEF_DEFER_LIBRARIES) GTEST_SKIP() << "built with BASRELIEF_DEFER_LIBRARIES=OFF";
  TempDir dir;
  auto loaded = [&](const std::string& args) {
    const std::string err = dir.file("loader.txt");
    const std::string command =
        "LD_DEBUG=files " + std::string(BASRELIEF_CLI) + " " + args + " > /dev/null 2> " + err;
    EXPECT_EQ(std::system(command.c_str()), 0) << args;
    std::ifstream in(err);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  };
  const std::vector<std::string> deferred = {
      "file=libembree3",     "file=libfftw3",      "file=libcholmod",
      "file=lib3MF",         "file=libOpenEXR",    "libbasrelief_exr.so",
      "file=libopencv_core", "libbasrelief_cv.so", "file=libtiff"};
  const std::string relief =
      loaded("relief " + std::string(BASRELIEF_EXAMPLE) + " -o " + dir.file("a.stl") + " -q");
  ASSERT_NE(relief.find("file=libpng16"), std::string::npos) << "LD_DEBUG said nothing";
  for (const std::string& library : deferred)
    EXPECT_EQ(relief.find(library), std::string::npos) << library << " loaded by a plain relief";
  // And they are there when needed: the DCT preconditioner's FFTW, the 3MF writer's lib3mf,
  // the adaptive mesh's feature lines' OpenCV module (and OpenCV).
  const std::string dct = loaded("relief " + std::string(BASRELIEF_EXAMPLE) + " -o " +
                                 dir.file("b.3mf") + " --mesh full --solver dct -q");
  EXPECT_NE(dct.find("file=libfftw3"), std::string::npos);
  EXPECT_NE(dct.find("file=lib3MF"), std::string::npos);
  const std::string adaptive = loaded("relief " + std::string(BASRELIEF_EXAMPLE) + " -o " +
                                      dir.file("c.stl") + " --mesh adaptive -q");
  for (const char* library : {"libbasrelief_cv.so", "file=libopencv_core"})
    EXPECT_NE(adaptive.find(library), std::string::npos) << library;
  // CGAL's Delaunay triangulation (adaptive) and constrained one (a solid) without GMP: CGAL's
  // exact fallback is Boost.Multiprecision's (CMakeLists.txt).
  const std::string solid = loaded("relief " + std::string(BASRELIEF_EXAMPLE) + " -o " +
                                   dir.file("s.stl") + " --mesh adaptive --solid --base 1 -q");
  for (const std::string* run : {&relief, &adaptive, &solid})
    EXPECT_EQ(run->find("file=libgmp"), std::string::npos);
  // Rendering: Embree; an EXR depth image: the OpenEXR module, and OpenEXR with it.
  br::write_mesh(dir.file("ball.obj"), br::uv_sphere(16, 8));
  const std::string render = loaded("render " + dir.file("ball.obj") + " -o " + dir.file("n.png") +
                                    " --size 32 --depth " + dir.file("d.exr") + " -q");
  for (const char* library : {"file=libembree3", "libbasrelief_exr.so", "file=libOpenEXR"})
    EXPECT_NE(render.find(library), std::string::npos) << library;
  // A TIFF normal image, written and read: libtiff.
  EXPECT_NE(loaded("render " + dir.file("ball.obj") + " -o " + dir.file("n.tif") + " --size 32 -q")
                .find("file=libtiff"),
            std::string::npos);
  EXPECT_NE(loaded("relief " + dir.file("n.tif") + " -o " + dir.file("t.stl") + " -q")
                .find("file=libtiff"),
            std::string::npos);
}

TEST(Cli, ParseErrorsPointAtTheirSubcommandsHelp) {
  // Regression: every parse error said "see basrelief relief --help", whatever the subcommand.
  TempDir logs;
  CliRun r = run("render --size 64", logs);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("see basrelief render --help"), std::string::npos) << r.err;
  r = run("preview", logs);
  EXPECT_NE(r.err.find("see basrelief preview --help"), std::string::npos) << r.err;
  r = run("", logs);
  EXPECT_NE(r.err.find("see basrelief --help"), std::string::npos) << r.err;
  EXPECT_EQ(lines(r.err), 1u);
}

// Depth images and the depth-based methods (issue 11), end to end.
TEST(Cli, DepthInputsRunEveryMethodThroughEveryOutput) {
  TempDir out, logs;
  br::write_mesh(out.file("ball.obj"), br::uv_sphere(32, 16));
  CliRun r = run("render " + out.file("ball.obj") + " -o " + out.file("n.png") +
                     " --size 64 --depth " + out.file("d.png") + " -q",
                 logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_EQ(run("render " + out.file("ball.obj") + " -o " + out.file("n2.png") +
                    " --size 64 --depth " + out.file("d.exr") + " -q",
                logs)
                .exit_code,
            0);
  r = relief(out.file("d.png") + " --method direct --mesh error --max-error 0.5% --solid -o " +
                 out.file("direct.stl") + " --report " + out.file("direct.json"),
             logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("depth: background from rule"), std::string::npos) << r.err;
  nlohmann::json report = read_json(out.file("direct.json"));
  EXPECT_EQ(report["input"]["kind"], "depth");
  EXPECT_EQ(report["input"]["background_from"], "rule");
  EXPECT_EQ(report["method"]["name"], "direct");
  EXPECT_LE(report["mesh"]["max_error_percent_of_height"].get<double>(), 0.5 + 1e-9);
  EXPECT_TRUE(
      br::count_edge_uses(br::read_mesh(out.file("direct.stl")).triangles).closed_manifold());

  r = relief(out.file("d.exr") + " --method weyrich2007 -o " + out.file("w.ply") + " --heightmap " +
                 out.file("w.png") + " --preview " + out.file("wp.png") + " --report " +
                 out.file("w.json") + " -q",
             logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  report = read_json(out.file("w.json"));
  EXPECT_EQ(report["input"]["background_from"], "nan");
  EXPECT_EQ(report["method"]["weyrich2007"]["alpha"], 10.0);
  EXPECT_EQ(report["mesh"]["mode"], "error");  // the default, for every method
  EXPECT_EQ(cv::imread(out.file("w.png"), cv::IMREAD_UNCHANGED).type(), CV_16UC1);

  r = relief(out.file("d.png") + " --method sun2009 --height 3 --width-mm 40 -o " +
                 out.file("s.obj") + " -q",
             logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NEAR(br::read_mesh(out.file("s.obj")).vertices.col(2).maxCoeff(), 3.0, 1e-6);

  // The paper's method on a depth image runs on its normals, and says so.
  r = relief(out.file("d.png") + " -o " + out.file("p.stl"), logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("normals computed from the depth"), std::string::npos) << r.err;

  // A model renders depth for the depth methods, or with --input depth.
  r = relief(out.file("ball.obj") + " --size 48 --method direct -o " + out.file("m.ply") +
                 " --report " + out.file("m.json") + " -q",
             logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  report = read_json(out.file("m.json"));
  EXPECT_EQ(report["input"]["kind"], "depth");
  EXPECT_EQ(report["input"]["background_from"], "render");
  // A unit sphere rendered 48 px wide with 5% margins shows a hemisphere 21.6 px deep, in pixels.
  EXPECT_NEAR(report["heights"]["max"].get<double>(), 48 * 0.9 / 2, 1.0);
}

TEST(Cli, BadDepthInputsGetOneLineExitTwoAndNoOutput) {
  TempDir in, logs, out;
  br::save_normal_image(in.file("normals.png"),
                        br::render_analytic_normals(br::spherical_cap(), 32, 32), 16);
  cv::Mat depth(32, 32, CV_16UC1, cv::Scalar(0));
  depth(cv::Rect(8, 8, 16, 16)).setTo(30000);
  cv::imwrite(in.file("d.png"), depth);
  cv::Mat colour(16, 16, CV_8UC3, cv::Scalar(10, 200, 30));
  cv::imwrite(in.file("colour.png"), colour);
  cv::imwrite(in.file("flat.png"), cv::Mat(16, 16, CV_16UC1, cv::Scalar(7)));
  cv::Mat inf(16, 16, CV_32FC1, cv::Scalar(1));
  inf.at<float>(5, 5) = std::numeric_limits<float>::infinity();
  cv::imwrite(in.file("inf.tif"), inf);
  {
    std::ifstream g(in.file("d.png"), std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(g)), std::istreambuf_iterator<char>());
    std::ofstream(in.file("truncated.png"), std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  }
  const std::string d = in.file("d.png"), o = " -o " + out.file("out.stl");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"colour as depth", in.file("colour.png") + " --input depth" + o},
      {"normals with a depth method", in.file("normals.png") + " --method direct" + o},
      {"invert on normals", in.file("normals.png") + " --invert" + o},
      {"all background", in.file("flat.png") + " --method direct" + o},
      {"infinite depth", in.file("inf.tif") + " --method direct" + o},
      {"truncated depth", in.file("truncated.png") + " --method direct" + o},
      {"negative depth scale", d + " --method direct --depth-scale -1" + o},
      {"negative blur", d + " --method direct --blur -1" + o},
      {"zero gamma", d + " --method direct --gamma 0" + o},
      {"adaptive with direct", d + " --method direct --mesh adaptive" + o},
      {"unknown method", d + " --method magic" + o},
      {"unknown input kind", d + " --input heights" + o},
      {"clip below 1", d + " --method sun2009 --sun-clip 0.5" + o},
      {"windows not numbers", d + " --method sun2009 --sun-windows a,b" + o},
      {"zero alpha", d + " --method weyrich2007 --weyrich-alpha 0" + o},
      {"depth too large", d + " --method direct --max-pixels 100" + o},
  };
  for (const auto& [what, args] : cases) {
    const CliRun r = relief(args, logs);
    EXPECT_EQ(r.exit_code, 2) << what << ": " << r.err;
    EXPECT_EQ(lines(r.err), 1u) << what << ": " << r.err;
    EXPECT_EQ(r.err.rfind("basrelief: ", 0), 0u) << what << ": " << r.err;
    EXPECT_EQ(out.entries(), 0u) << what << " left a file behind";
  }
}

// --threads sets the process's thread count; the library's reductions are deterministic, so the
// written bytes must not depend on it. The image is large enough (768 px) for every parallel
// stage to split its work, in each mesh mode.
TEST(Cli, OneAndTwoThreadsWriteTheSameBytes) {
  TempDir out, logs;
  const std::string input = out.file("medallion-768.png");
  br::save_normal_image(input, br::render_analytic_normals(br::medallion_scene(), 768, 768), 16);
  const auto bytes = [](const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  };
  // The last: a triangle budget, shared by the error mesh's two pieces on two threads.
  for (const char* mode : {"adaptive", "full", "error", "error --triangles 40000"}) {
    std::string written[2];
    for (int threads = 1; threads <= 2; ++threads) {
      const std::string mesh =
          out.file(std::to_string(std::strlen(mode)) + std::to_string(threads) + ".ply");
      const CliRun r = relief(
          input + " -o " + mesh + " --mesh " + mode + " --threads " + std::to_string(threads),
          logs);
      ASSERT_EQ(r.exit_code, 0) << mode << ": " << r.err;
      written[threads - 1] = bytes(mesh);
    }
    EXPECT_FALSE(written[0].empty()) << mode;
    EXPECT_TRUE(written[0] == written[1]) << mode << ": the mesh depends on the thread count";
  }
  EXPECT_EQ(relief(input + " -o " + out.file("x.ply") + " --threads 0", logs).exit_code, 2);
}
