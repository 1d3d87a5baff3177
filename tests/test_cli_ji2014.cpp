// End-to-end: `basrelief relief --method ji2014` with --layers, and its bad inputs.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "basrelief/io.h"
#include "basrelief/render.h"
#include "test_helpers.h"

namespace br = basrelief;
using br::testing::TempDir;

namespace {

using br::testing::CliRun;

CliRun run_cli(const std::string& args, const TempDir& logs) {
  return br::testing::run_cli(BASRELIEF_CLI, args, logs);
}

}  // namespace

// The command: ji2014 runs on a normal image with --layers; bad --layers inputs get one line on
// stderr, exit 2 and no output.
TEST(Ji2014, CliRunsWithLayersAndRefusesBadLayerImages) {
  TempDir in, out, logs;
  const int size = 48;
  br::save_normal_image(in.file("n.png"),
                        br::render_analytic_normals(br::medallion_scene(), size, size), 16);
  cv::Mat halves(size, size, CV_8UC1, cv::Scalar(0));
  halves(cv::Rect(0, 0, size / 2, size)).setTo(255);
  cv::imwrite(in.file("layers.png"), halves);
  cv::imwrite(in.file("small.png"), cv::Mat(size / 2, size, CV_8UC1, cv::Scalar(0)));
  std::ofstream(in.file("junk.png")) << "not an image";
  const std::string n = in.file("n.png");
  // Full and error meshes, through the solid, heightmap, preview and report paths.
  for (const std::string mesh : {"full", "error"}) {
    const CliRun ok = run_cli(
        "relief " + n + " --method ji2014 --layers " + in.file("layers.png") +
            " --ji-style 0.7 --mesh " + mesh + " --solid --width-mm 50 -o " +
            out.file(mesh + ".stl") + " --heightmap " + out.file(mesh + "-h.png") + " --preview " +
            out.file(mesh + "-p.png") + " --report " + out.file(mesh + ".json"),
        logs);
    EXPECT_EQ(ok.exit_code, 0) << mesh << ": " << ok.err;
    for (const std::string suffix : {".stl", "-h.png", "-p.png", ".json"})
      EXPECT_TRUE(std::filesystem::exists(out.file(mesh + suffix))) << mesh << suffix;
    std::ifstream report(out.file(mesh + ".json"));
    const std::string text((std::istreambuf_iterator<char>(report)),
                           std::istreambuf_iterator<char>());
    EXPECT_NE(text.find("\"ji2014\""), std::string::npos) << mesh;
  }
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"wrong size", n + " --method ji2014 --layers " + in.file("small.png")},
      {"unreadable", n + " --method ji2014 --layers " + in.file("junk.png")},
      {"missing", n + " --method ji2014 --layers " + in.file("none.png")},
      {"layers without ji2014", n + " --layers " + in.file("layers.png")},
      {"style out of range", n + " --method ji2014 --ji-style 2"},
      {"adaptive", n + " --method ji2014 --mesh adaptive"},
  };
  for (const auto& [what, args] : cases) {
    const CliRun r = run_cli("relief " + args + " -o " + out.file("bad.stl"), logs);
    EXPECT_EQ(r.exit_code, 2) << what << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << what << ": " << r.err;
    EXPECT_FALSE(std::filesystem::exists(out.file("bad.stl"))) << what;
  }
}
