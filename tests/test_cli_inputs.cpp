// End-to-end (issue 13): the inputs and outputs as users meet them: --background, --origin,
// pipes (-o -, --report -), batches, progress, triangle budgets the input cannot meet.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <cstring>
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

using br::testing::CliRun;

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

CliRun run(const std::string& args, const TempDir& logs) {
  return br::testing::run_cli(BASRELIEF_CLI, args, logs);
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

namespace {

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

// The bounding box (min x, y, z, max x, y, z) of a mesh file as written: STL and PLY read back,
// 3MF's model XML parsed.
std::array<double, 6> bounds_of(const std::string& path) {
  std::array<double, 6> b{1e300, 1e300, 1e300, -1e300, -1e300, -1e300};
  if (path.size() > 4 && path.substr(path.size() - 4) == ".3mf") {
    const std::string xml = unzip_member(path, "3D/3dmodel.model");
    for (std::size_t at = xml.find("<vertex "); at != std::string::npos;
         at = xml.find("<vertex ", at + 1))
      for (int k = 0; k < 3; ++k) {
        const std::string attribute = std::string(" ") + "xyz"[k] + "=\"";
        // strtod on the text in place: a substr here copied the rest of the file for each
        // coordinate (quadratic; minutes under ASan).
        const double v =
            std::strtod(xml.c_str() + xml.find(attribute, at) + attribute.size(), nullptr);
        b[k] = std::min(b[k], v);
        b[k + 3] = std::max(b[k + 3], v);
      }
    return b;
  }
  const br::ReliefMesh m = br::read_mesh(path);
  for (int k = 0; k < 3; ++k) {
    b[k] = m.vertices.col(k).minCoeff();
    b[k + 3] = m.vertices.col(k).maxCoeff();
  }
  return b;
}

}  // namespace

// --origin puts x and y from 0 and z = 0 at the solid's bottom, its top or its middle, in every
// format; the report says by how much it moved, the heightmap's Z range follows, and compare
// --normals still measures the relief (from the report's frame, or fitted on a plaque).
TEST(CliInputs, OriginPutsTheWrittenMeshWhereAsked) {
  TempDir out, logs;
  const std::string example = BASRELIEF_EXAMPLE;
  // 80 mm wide, 4 mm relief on a 2 mm base: z spans 6 mm.
  const std::string size = " --width-mm 80 --height 4 --solid --base 2 -q";
  CliRun r = run("relief " + example + " -o " + out.file("image.stl") + size + " --report " +
                     out.file("image.json"),
                 logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::array<double, 6> image = bounds_of(out.file("image.stl"));
  EXPECT_NEAR(image[0], 80.0 / 255 * 0.5, 1e-4);  // the image's frame: half a pixel from 0
  EXPECT_NEAR(image[2], -2.0, 1e-4);
  EXPECT_NEAR(image[5], 4.0, 1e-4);
  const double stated = read_json(out.file("image.json"))["appearance_error"]["mean"].get<double>();
  const double depth = image[4] - image[1];

  for (const auto& [origin, z_lo, z_hi] :
       {std::tuple{"bottom", 0.0, 6.0}, std::tuple{"top", -6.0, 0.0},
        std::tuple{"center", -3.0, 3.0}}) {
    for (const char* ext : {".stl", ".3mf", ".ply"}) {
      const std::string mesh = out.file(std::string(origin) + ext);
      SCOPED_TRACE(mesh);
      r = run("relief " + example + " -o " + mesh + size + " --origin " + origin + " --report " +
                  out.file("r.json") + " --heightmap " + out.file("h.png"),
              logs);
      ASSERT_EQ(r.exit_code, 0) << r.err;
      const std::array<double, 6> b = bounds_of(mesh);
      EXPECT_NEAR(b[0], 0.0, 1e-4);
      EXPECT_NEAR(b[1], 0.0, 1e-4);
      EXPECT_NEAR(b[2], z_lo, 1e-4);
      EXPECT_NEAR(b[3], 80.0, 1e-4);
      EXPECT_NEAR(b[4], depth, 1e-4);
      EXPECT_NEAR(b[5], z_hi, 1e-4);
      const nlohmann::json report = read_json(out.file("r.json"));
      EXPECT_EQ(report["heights"]["origin"], origin);
      const std::vector<double> offset = report["heights"]["offset"];
      EXPECT_NEAR(offset[0], -image[0], 1e-4);
      EXPECT_NEAR(offset[2], z_lo + 2.0, 1e-4);  // the background (z = 0 before) moved here
      EXPECT_NEAR(report["heightmap"]["z_black"].get<double>(), z_lo + 2.0, 1e-6);
      EXPECT_NEAR(report["heightmap"]["z_white"].get<double>(), z_hi, 1e-6);
    }
    // The appearance error from the written file and its report is the one the relief stated.
    r = run("compare " + out.file(std::string(origin) + ".stl") + " --normals " + example +
                " --report " + out.file("r.json") + " --json " + out.file("a.json"),
            logs);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NEAR(read_json(out.file("a.json"))["mean"].get<double>(), stated, 1e-3) << origin;
  }
  // Without a report the frame of a moved plaque is fitted from its extent (no --height here:
  // heights are then scaled as x and y are).
  r = run("relief " + example + " -o " + out.file("p.stl") +
              " --width-mm 80 --origin top -q --report " + out.file("p.json"),
          logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = run(
      "compare " + out.file("p.stl") + " --normals " + example + " --json " + out.file("a.json"),
      logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json fitted = read_json(out.file("a.json"));
  EXPECT_EQ(fitted["frame"]["from"], "fitted");
  EXPECT_NEAR(fitted["mean"].get<double>(),
              read_json(out.file("p.json"))["appearance_error"]["mean"].get<double>(), 1e-3);
}

namespace {

// Runs a shell pipeline: the CLI's stdout through `cat` into a file (a pipe, not a file, is the
// CLI's stdout), stderr into another.
CliRun run_piped(const std::string& args, const TempDir& logs) {
  const std::string out = logs.file("piped.bin"), err = logs.file("stderr.txt");
  const std::string command = br::testing::cli_command(BASRELIEF_CLI) + " " + args + " 2> " + err +
                              " | cat > " + out + "; exit ${PIPESTATUS[0]}";
  const int status = std::system(("bash -c '" + command + "'").c_str());
  CliRun r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = read_file(out);
  r.err = read_file(err);
  return r;
}

template <class T>
T little_endian(const std::string& bytes, std::size_t at) {
  T v{};
  std::memcpy(&v, bytes.data() + at, sizeof v);
  return v;
}

}  // namespace

// -o - writes the binary STL (or --format ply) to stdout and nothing else goes there; --report -
// writes the JSON there; every human message stays on stderr.
TEST(CliInputs, PipesCarryTheMeshOrTheReportAndNothingElse) {
  TempDir out, logs;
  const std::string example = BASRELIEF_EXAMPLE;
  CliRun r = run_piped("relief " + example + " -o - --report " + out.file("r.json"), logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json report = read_json(out.file("r.json"));
  const auto facets = report["mesh"]["facets"].get<std::uint32_t>();
  // Binary STL: 80-byte header, the count, 50 bytes a triangle, and not one byte more.
  ASSERT_GE(r.out.size(), 84u);
  EXPECT_EQ(little_endian<std::uint32_t>(r.out, 80), facets);
  EXPECT_EQ(r.out.size(), 84u + 50u * facets);
  EXPECT_EQ(report["bytes_written"]["mesh"].get<std::size_t>(), r.out.size());
  EXPECT_EQ(report["heights"]["units"], "mm");  // an STL, in mm as a file would be
  EXPECT_NE(r.err.find("wrote stdout: " + std::to_string(facets) + " triangles"), std::string::npos)
      << r.err;
  // The triangles are the mesh: the same bytes as a file written the same way, after the header.
  ASSERT_EQ(run("relief " + example + " -o " + out.file("m.stl") + " -q", logs).exit_code, 0);
  EXPECT_TRUE(read_file(out.file("m.stl")).substr(80) == r.out.substr(80));

  r = run_piped("relief " + example + " -o - --format ply -q --mesh full", logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  const std::size_t end = r.out.find("end_header\n");
  ASSERT_NE(end, std::string::npos);
  EXPECT_EQ(r.out.rfind("ply\nformat binary_little_endian 1.0\n", 0), 0u);
  EXPECT_NE(r.out.find("element vertex " + std::to_string(256 * 256) + "\n"), std::string::npos);
  EXPECT_NE(r.out.find("element face " + std::to_string(2 * 255 * 255) + "\n"), std::string::npos);
  // x, y, z floats per vertex, then a count byte and three ints per face.
  EXPECT_EQ(r.out.size(), end + 11 + 12u * 256 * 256 + 13u * 2 * 255 * 255);

  r = run_piped("relief " + example + " -o " + out.file("m.ply") + " --report -", logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  report = nlohmann::json::parse(r.out);  // stdout holds the JSON and only it
  EXPECT_EQ(report["schema"], "basrelief-report");
  EXPECT_EQ(report["output"], out.file("m.ply"));
  EXPECT_NE(r.err.find("wrote stdout"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("\"schema\""), std::string::npos);

  // A failure writes nothing to stdout.
  r = run_piped("relief " + out.file("missing.png") + " -o -", logs);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.out.size(), 0u);
  EXPECT_EQ(lines(r.err), 1u) << r.err;
}

TEST(CliInputs, BadPipeRequestsGetOneLineExitTwoAndNoOutput) {
  TempDir out, logs;
  const std::string example = BASRELIEF_EXAMPLE;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"both to stdout", "relief " + example + " -o - --report -"},
      {"format contradicts the extension",
       "relief " + example + " -o " + out.file("m.ply") + " --format stl"},
      {"unknown format", "relief " + example + " -o - --format xyz"},
      {"levels to stdout", "relief " + example + " -o - --k 1/2,5/9"},
      {"report levels to stdout",
       "relief " + example + " -o " + out.file("m.ply") + " --k 1/2,5/9 --report -"},
  };
  for (const auto& [what, args] : cases) {
    const CliRun r = run_piped(args, logs);
    EXPECT_EQ(r.exit_code, 2) << what << ": " << r.err;
    EXPECT_EQ(lines(r.err), 1u) << what << ": " << r.err;
    EXPECT_EQ(r.out.size(), 0u) << what;
    EXPECT_EQ(out.entries(), 0u) << what << " left a file behind";
  }
}

namespace {

// The rows of the batch's table on stdout, split on runs of two or more spaces.
std::vector<std::vector<std::string>> table_rows(const std::string& out) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream lines_in(out);
  for (std::string line; std::getline(lines_in, line);) {
    std::vector<std::string> cells;
    std::size_t at = 0;
    while (at < line.size()) {
      std::size_t end = line.find("  ", at);
      cells.push_back(line.substr(at, end - at));
      if (end == std::string::npos) break;
      at = line.find_first_not_of(' ', end);
      if (at == std::string::npos) break;
    }
    rows.push_back(cells);
  }
  return rows;
}

}  // namespace

// One mesh and one report per input, named after it (folders in front when names repeat), a bad
// file failing on its own, the table, a non-zero exit, and the inputs untouched.
TEST(CliInputs, BatchMakesOneReliefPerInputAndGoesOnPastABadFile) {
  TempDir in, out, logs;
  std::filesystem::create_directories(in.path() / "a");
  std::filesystem::create_directories(in.path() / "b");
  br::save_normal_image(in.file("a/map.png"),
                        br::render_analytic_normals(br::spherical_cap(), 48, 48), 16);
  br::save_normal_image(in.file("b/map.png"),
                        br::render_analytic_normals(br::elliptic_bump(), 40, 40), 8);
  ASSERT_TRUE(cv::imwrite(in.file("white.png"), cap_on({255, 255, 255}, 56)));
  std::ofstream(in.file("broken.png")) << "not an image\n";
  const std::string before = read_file(in.file("a/map.png"));
  const std::vector<std::string> inputs = {in.file("a/map.png"), in.file("broken.png"),
                                           in.file("b/map.png"), in.file("white.png")};
  std::string args = "batch";
  for (const std::string& input : inputs) args += " " + input;
  const CliRun r =
      run(args + " --out-dir " + out.file("reliefs") + " --jobs 2 --width-mm 50", logs);
  EXPECT_EQ(r.exit_code, 2) << r.err;  // the broken file's code
  const std::filesystem::path dir = out.path() / "reliefs";
  for (const char* name : {"a-map", "b-map", "white"}) {
    SCOPED_TRACE(name);
    const br::ReliefMesh mesh = br::read_mesh((dir / (std::string(name) + ".stl")).string());
    EXPECT_NEAR(mesh.vertices.col(0).maxCoeff() - mesh.vertices.col(0).minCoeff(), 50.0, 1e-3);
    const nlohmann::json report = read_json((dir / (std::string(name) + ".json")).string());
    EXPECT_EQ(report["mesh"]["facets"].get<long>(), mesh.triangles.rows());
  }
  EXPECT_EQ(read_json((dir / "white.json").string())["input"]["background_from"], "rule");
  EXPECT_FALSE(std::filesystem::exists(dir / "broken.stl"));
  std::size_t files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    ++files;
    EXPECT_NE(entry.path().filename().string()[0], '.') << "a staging file was left";
  }
  EXPECT_EQ(files, 6u);
  EXPECT_TRUE(read_file(in.file("a/map.png")) == before);

  const std::vector<std::vector<std::string>> rows = table_rows(r.out);
  ASSERT_EQ(rows.size(), 1 + inputs.size()) << r.out;
  EXPECT_EQ(rows[0][0], "input");
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    SCOPED_TRACE(inputs[i]);
    ASSERT_GE(rows[i + 1].size(), 2u) << r.out;
    EXPECT_EQ(rows[i + 1][0], inputs[i]);  // in the order given, whatever order they ended in
    EXPECT_EQ(rows[i + 1][1], i == 1 ? "failed" : "ok");
  }
  EXPECT_NE(rows[2].back().find("not a PNG, TIFF or OpenEXR image"), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("batch: 3 of 4 inputs made their relief"), std::string::npos) << r.err;

  // Every input fine: exit 0.
  const CliRun ok =
      run("batch " + in.file("white.png") + " --out-dir " + out.file("again") + " -q", logs);
  EXPECT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_EQ(ok.err, "");
  EXPECT_EQ(table_rows(ok.out).size(), 2u);
}

// The shared normal maps (research-use, not committed): a batch over some of them and a broken
// file. Skips when they are absent.
TEST(CliInputs, BatchOverTheSharedNormalMaps) {
  const std::filesystem::path maps = std::filesystem::path(BASRELIEF_DATA_DIR) / "normal_maps";
  std::vector<std::string> inputs;
  for (const char* name : {"diligent/bear", "diligent/pot1", "diligent/cow"})
    if (std::filesystem::exists(maps / name / "normal_map.png"))
      inputs.push_back((maps / name / "normal_map.png").string());
  if (inputs.empty()) GTEST_SKIP() << "no shared normal maps in " << maps;
  TempDir in, out, logs;
  std::ofstream(in.file("truncated.png")) << read_file(inputs[0]).substr(0, 2000);
  std::string args = "batch";
  for (const std::string& input : inputs) args += " " + input;
  const CliRun r = run(
      args + " " + in.file("truncated.png") + " --out-dir " + out.file("o") + " --jobs 2 -q", logs);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_EQ(lines(r.err), 2u) << r.err;  // quiet: the failure's line and the count only
  const std::vector<std::vector<std::string>> rows = table_rows(r.out);
  ASSERT_EQ(rows.size(), inputs.size() + 2) << r.out;
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    EXPECT_EQ(rows[i + 1][1], "ok") << r.out;
    const std::string name = std::filesystem::path(inputs[i]).parent_path().filename().string();
    const nlohmann::json report = read_json(out.file("o/" + name + "-normal_map.json"));
    // These maps have a white background: found, not "repaired".
    EXPECT_EQ(report["input"]["background_from"], "rule") << name;
    EXPECT_GT(report["mesh"]["facets"].get<long>(), 1000) << name;
  }
  EXPECT_EQ(rows.back()[1], "failed");
}

TEST(CliInputs, BadBatchesGetOneLineExitTwoAndNoOutput) {
  TempDir in, out, logs;
  ASSERT_TRUE(cv::imwrite(in.file("white.png"), cap_on({255, 255, 255})));
  std::ofstream(out.file("a-file")) << "x";
  br::write_mesh(in.file("ball.stl"), br::uv_sphere(8, 6));
  const std::string good = in.file("white.png");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"out-dir is a file", "batch " + good + " --out-dir " + out.file("a-file")},
      {"a one-file option", "batch " + good + " --out-dir " + out.file("o") + " --heightmap h.png"},
      {"a report path", "batch " + good + " --out-dir " + out.file("o") + " --report r.json"},
      {"the same input twice", "batch " + good + " " + good + " --out-dir " + out.file("o")},
      {"output over an input", "batch " + in.file("ball.stl") + " --out-dir " + in.path().string()},
      {"no jobs", "batch " + good + " --out-dir " + out.file("o") + " --jobs 0"},
      {"no out-dir", "batch " + good},
  };
  for (const auto& [what, args] : cases) {
    const CliRun r = run(args, logs);
    EXPECT_EQ(r.exit_code, 2) << what << ": " << r.err;
    EXPECT_EQ(lines(r.err), 1u) << what << ": " << r.err;
    EXPECT_EQ(r.out, "") << what;
    EXPECT_EQ(out.entries(), 1u) << what << " left a file behind";  // only a-file
  }
  EXPECT_EQ(read_file(in.file("ball.stl")).size(), 84u + 50u * 2 * 8 * 5);
}

// The progress bar: on a terminal every stage over the threshold shows (a bar, then a line with
// its time); piped, not a byte of it. The threshold is lowered to 0 s through the CLI's test knob
// so that a short run has stages to show; the terminal is util-linux's `script` (skipped without).
TEST(CliInputs, ProgressBarOnATerminalOnlyAndNeverWhenPiped) {
  TempDir in, out, logs;
  br::save_normal_image(in.file("m.png"),
                        br::render_analytic_normals(br::medallion_scene(), 512, 512), 16);
  const std::string args =
      "relief " + in.file("m.png") + " -o " + out.file("m.ply") + " --mesh full";
  ::setenv("BASRELIEF_PROGRESS_AFTER", "0", 1);
  const CliRun piped = run(args, logs);
  ASSERT_EQ(piped.exit_code, 0) << piped.err;
  EXPECT_EQ(piped.err.find('\r'), std::string::npos) << piped.err;
  EXPECT_EQ(piped.err.find('\033'), std::string::npos) << piped.err;
  EXPECT_EQ(piped.err.find("solve: "), std::string::npos) << piped.err;
  EXPECT_NE(piped.err.find("wrote " + out.file("m.ply")), std::string::npos) << piped.err;

  if (std::system("command -v script > /dev/null 2>&1") != 0) {
    ::unsetenv("BASRELIEF_PROGRESS_AFTER");
    GTEST_SKIP() << "no script(1) for a pseudo-terminal";
  }
  const std::string typescript = logs.file("tty.txt");
  const std::string command = "script -qec \"" + br::testing::cli_command(BASRELIEF_CLI) + " " +
                              args + "\" /dev/null > " + typescript + " 2>&1";
  const int status = std::system(command.c_str());
  ::unsetenv("BASRELIEF_PROGRESS_AFTER");
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << read_file(typescript);
  const std::string tty = read_file(typescript);
  EXPECT_NE(tty.find("\r\033[K"), std::string::npos) << tty;  // a bar was drawn and cleared
  for (const char* stage : {"load: ", "solve: ", "write: "})
    EXPECT_NE(tty.find(stage), std::string::npos) << stage << "\n" << tty;
  // --quiet: nothing, even on a terminal.
  const std::string quiet = "script -qec \"" + br::testing::cli_command(BASRELIEF_CLI) + " " +
                            args + " -q\" /dev/null > " + typescript + " 2>&1";
  ::setenv("BASRELIEF_PROGRESS_AFTER", "0", 1);
  ASSERT_EQ(std::system(quiet.c_str()), 0);
  ::unsetenv("BASRELIEF_PROGRESS_AFTER");
  EXPECT_EQ(read_file(typescript), "");
}

// --triangles below what the relief needs says what it gave and what it costs; beyond what the
// image allows it is refused.
TEST(CliInputs, TriangleBudgetsTheInputCannotMeetAreSaid) {
  TempDir out, logs;
  const std::string example = BASRELIEF_EXAMPLE;
  CliRun r = run("relief " + example + " -o " + out.file("e.ply") + " --triangles 10 --report " +
                     out.file("e.json"),
                 logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json report = read_json(out.file("e.json"));
  EXPECT_EQ(report["mesh"]["facets"], 10);
  ASSERT_EQ(report["warnings"].size(), 1u);
  const std::string warning = report["warnings"][0];
  EXPECT_NE(warning.find("a budget of 10 triangles leaves a largest height error"),
            std::string::npos)
      << warning;
  // The percentage it states is the report's own.
  const double percent = report["mesh"]["max_error_percent_of_height"].get<double>();
  EXPECT_GT(percent, 10.0);
  char stated[16];
  std::snprintf(stated, sizeof stated, "%.0f%%", percent);
  EXPECT_NE(warning.find(stated), std::string::npos) << warning;
  EXPECT_NE(r.err.find("warning: " + warning), std::string::npos) << r.err;

  // Adaptive: the outline alone needs more; it says how many it gave.
  r = run("relief " + example + " -o " + out.file("a.ply") +
              " --mesh adaptive --triangles 10 --report " + out.file("a.json"),
          logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  report = read_json(out.file("a.json"));
  const std::string gave = std::to_string(report["mesh"]["facets"].get<long>());
  EXPECT_NE(r.err.find("warning: asked for 10 triangles, got " + gave), std::string::npos) << r.err;

  // A budget the relief can use: no warning.
  r = run("relief " + example + " -o " + out.file("ok.ply") + " --triangles 20000 --report " +
              out.file("ok.json"),
          logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(read_json(out.file("ok.json"))["warnings"].empty()) << r.err;

  // More than the pixel grid has: refused, nothing written.
  TempDir empty;
  for (const char* mesh : {"error", "adaptive"}) {
    r = run("relief " + example + " -o " + empty.file("x.stl") + " --mesh " + mesh +
                " --triangles 10000000",
            logs);
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_EQ(lines(r.err), 1u) << r.err;
    EXPECT_NE(r.err.find("more than the 256 x 256 image's pixel grid has"), std::string::npos)
        << r.err;
    EXPECT_EQ(empty.entries(), 0u);
  }
}
