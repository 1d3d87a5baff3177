// End-to-end (issue 13): the inputs and outputs as users meet them: --background, --origin,
// pipes (-o -, --report -), batches, progress, triangle budgets the input cannot meet.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "basrelief/export.h"
#include "basrelief/io.h"
#include "basrelief/render.h"
#include "test_helpers.h"

namespace br = basrelief;
using br::testing::TempDir;

namespace {

struct CliRun {
  int exit_code = -1;
  std::string out, err;
};

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Runs the CLI with stdout and stderr captured to files (neither is a terminal, as when piped).
CliRun run(const std::string& args, const TempDir& logs) {
  const std::string out = logs.file("stdout.bin"), err = logs.file("stderr.txt");
  const std::string command =
      br::testing::cli_command(BASRELIEF_CLI) + " " + args + " > " + out + " 2> " + err;
  const int status = std::system(command.c_str());
  CliRun r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = read_file(out);
  r.err = read_file(err);
  std::filesystem::remove(out);
  std::filesystem::remove(err);
  return r;
}

std::size_t lines(const std::string& s) {
  return static_cast<std::size_t>(std::count(s.begin(), s.end(), '\n'));
}

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

// The cap of a sphere on a background of one colour (BGR for OpenCV), no alpha, 8-bit.
cv::Mat cap_on(const cv::Scalar& bgr, int size = 64) {
  const br::NormalImage cap = br::render_analytic_normals(br::spherical_cap(), size, size);
  cv::Mat m(size, size, CV_8UC3, bgr);
  for (int r = 0; r < size; ++r)
    for (int c = 0; c < size; ++c) {
      if (!cap.foreground[cap.index(c, r)]) continue;
      const Eigen::Vector3f& n = cap.normals[cap.index(c, r)];
      auto byte = [](float v) { return static_cast<std::uint8_t>(std::lrint((v + 1) * 127.5)); };
      m.at<cv::Vec3b>(r, c) = {byte(n.z()), byte(n.y()), byte(n.x())};
    }
  return m;
}

std::size_t cap_foreground(int size = 64) {
  const br::NormalImage cap = br::render_analytic_normals(br::spherical_cap(), size, size);
  return static_cast<std::size_t>(std::count(cap.foreground.begin(), cap.foreground.end(), 1));
}

}  // namespace

// A white background (common in published maps) is found, said on stderr and in the report, and
// --cutout then cuts; --background none keeps the whole frame, a colour given finds the same.
TEST(CliInputs, WhiteBackgroundIsFoundSaidAndReported) {
  TempDir in, out, logs;
  ASSERT_TRUE(cv::imwrite(in.file("white.png"), cap_on({255, 255, 255})));
  const std::size_t object = cap_foreground();
  CliRun r = run("relief " + in.file("white.png") + " -o " + out.file("m.ply") +
                     " --mesh full --cutout --report " + out.file("r.json"),
                 logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("background: auto: the border's uniform colour (255, 255, 255)"),
            std::string::npos)
      << r.err;
  nlohmann::json report = read_json(out.file("r.json"));
  EXPECT_EQ(report["input"]["background_from"], "rule");
  EXPECT_EQ(report["input"]["foreground_pixels"], object);
  EXPECT_EQ(report["input"]["background_pixels"], 64 * 64 - object);
  EXPECT_EQ(report["input"]["background_colour"], (std::vector<double>{1.0, 1.0, 1.0}));
  EXPECT_EQ(report["input"]["repaired_pixels"], 0);
  const std::size_t cut_facets = report["mesh"]["facets"].get<std::size_t>();
  EXPECT_LT(cut_facets, 2u * 63 * 63 / 2);  // the cut-out is the disc and its rim, not the frame

  r = run("relief " + in.file("white.png") + " -o " + out.file("m.ply") +
              " --mesh full --background white --cutout --report " + out.file("r.json"),
          logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  report = read_json(out.file("r.json"));
  EXPECT_EQ(report["input"]["background_from"], "colour");
  EXPECT_EQ(report["input"]["foreground_pixels"], object);
  EXPECT_EQ(report["mesh"]["facets"].get<std::size_t>(), cut_facets);

  r = run("relief " + in.file("white.png") + " -o " + out.file("m.ply") +
              " --mesh full --background none --report " + out.file("r.json"),
          logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("background: as given: none"), std::string::npos) << r.err;
  report = read_json(out.file("r.json"));
  EXPECT_EQ(report["input"]["background_from"], "none");
  EXPECT_EQ(report["input"]["background_pixels"], 0);
  EXPECT_EQ(report["input"]["foreground_pixels"], 64 * 64);
}

// A noisy grey border: no background taken, and a warning on stderr and in the report.
TEST(CliInputs, NoisyBorderWarns) {
  TempDir in, out, logs;
  cv::Mat m = cap_on({128, 128, 128});
  cv::Mat noise(m.size(), CV_8UC3);
  cv::randu(noise, cv::Scalar::all(0), cv::Scalar::all(5));  // 0..4
  const br::NormalImage cap = br::render_analytic_normals(br::spherical_cap(), 64, 64);
  for (int r = 0; r < 64; ++r)
    for (int c = 0; c < 64; ++c)
      if (!cap.foreground[cap.index(c, r)])
        for (int k = 0; k < 3; ++k) m.at<cv::Vec3b>(r, c)[k] += noise.at<cv::Vec3b>(r, c)[k];
  ASSERT_TRUE(cv::imwrite(in.file("noisy.png"), m));
  const CliRun r = run("relief " + in.file("noisy.png") + " -o " + out.file("m.ply") +
                           " --mesh full --report " + out.file("r.json"),
                       logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("warning: the border looks like a background"), std::string::npos) << r.err;
  const nlohmann::json report = read_json(out.file("r.json"));
  EXPECT_EQ(report["input"]["background_from"], "none");
  ASSERT_EQ(report["input"]["warnings"].size(), 1u);
}

// Every new parser of user input: one line, exit 2, nothing written.
TEST(CliInputs, BadInputsOfTheseOptionsGetOneLineExitTwoAndNoOutput) {
  TempDir in, out, logs;
  ASSERT_TRUE(cv::imwrite(in.file("white.png"), cap_on({255, 255, 255})));
  ASSERT_TRUE(cv::imwrite(in.file("blank.png"), cv::Mat(32, 32, CV_8UC3, cv::Scalar(255, 0, 0))));
  const std::string good = in.file("white.png"), o = " -o " + out.file("out.stl");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"unknown background", "relief " + good + o + " --background purple"},
      {"short hex colour", "relief " + good + o + " --background '#fff'"},
      {"colour out of range", "relief " + good + o + " --background 300,0,0"},
      {"mask mode without mask", "relief " + good + o + " --background mask"},
      {"mask with none", "relief " + good + o + " --background none --mask " + good},
      {"colour with a mask", "relief " + good + o + " --background 0,0,0 --mask " + good},
      {"one colour: all background", "relief " + in.file("blank.png") + o},
      {"compare background without normals",
       "compare " + out.file("a.stl") + " " + out.file("b.stl") + " --background none"},
  };
  for (const auto& [what, args] : cases) {
    const CliRun r = run(args, logs);
    EXPECT_EQ(r.exit_code, 2) << what << ": " << r.err;
    EXPECT_EQ(lines(r.err), 1u) << what << ": " << r.err;
    EXPECT_EQ(r.err.rfind("basrelief: ", 0), 0u) << what << ": " << r.err;
    EXPECT_EQ(out.entries(), 0u) << what << " left a file behind";
  }
}
