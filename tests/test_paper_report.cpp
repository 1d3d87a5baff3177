// The paper report program (bench/paper, `make paper`) on its smoke input, a 96 px synthetic
// medallion: the report and its JSON exist, hold every section, agree with each other and with
// what the library defines (grid facet counts, binary STL sizes, Eq. 8 of a mesh whose vertices
// lie on the reference).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Runs the program with `args`, output into a fresh folder; returns its exit status.
int run_paper(const std::string& args, const fs::path& out) {
  fs::remove_all(out);
  const std::string command = std::string("'") + BASRELIEF_PAPER + "' --out '" + out.string() +
                              "' " + args + " >'" + out.string() + ".log' 2>&1";
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

fs::path scratch(const std::string& name) {
  return fs::temp_directory_path() /
         ("basrelief-paper-test-" + std::to_string(::getpid()) + "-" + name);
}

class PaperReport : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    out_ = new fs::path(scratch("smoke"));
    status_ = run_paper("--smoke", *out_);
  }
  static void TearDownTestSuite() {
    std::error_code ignored;
    fs::remove_all(*out_, ignored);
    fs::remove(out_->string() + ".log", ignored);
    delete out_;
  }
  void SetUp() override {
    ASSERT_EQ(status_, 0) << read_text(out_->string() + ".log");
    report_ = json::parse(read_text(*out_ / "report.json"));
    markdown_ = read_text(*out_ / "report.md");
  }
  static fs::path* out_;
  static int status_;
  json report_;
  std::string markdown_;
};
fs::path* PaperReport::out_ = nullptr;
int PaperReport::status_ = -1;

TEST_F(PaperReport, HoldsEverySectionAndTheRunsFacts) {
  EXPECT_EQ(report_["schema"], "basrelief-paper-report");
  for (const char* key : {"environment", "run", "paper", "levels", "fig3", "fig8", "fig9",
                          "outline", "methods", "models_measured", "skipped", "failures"})
    EXPECT_TRUE(report_.contains(key)) << key;
  EXPECT_EQ(report_["models_measured"].size(), 1u);
  EXPECT_TRUE(report_["failures"].empty());
  EXPECT_GE(report_["environment"]["machine"]["cores"].get<int>(), 1);
  EXPECT_FALSE(report_["environment"]["libraries"]["CGAL"].get<std::string>().empty());
  EXPECT_TRUE(report_["run"]["load_average_start"].is_array());
  for (const char* heading : {"## Fig. 6 and Fig. 1", "## Fig. 7", "## The size claim", "## Fig. 3",
                              "## Fig. 8 and Fig. 9", "## Small images"})
    EXPECT_NE(markdown_.find(heading), std::string::npos) << heading;
  // The paper's numbers are there, and labelled as the paper's.
  EXPECT_NE(markdown_.find("paper's facets"), std::string::npos);
  EXPECT_NE(markdown_.find("| 686k | 45.2 |"), std::string::npos);
}

TEST_F(PaperReport, LevelsAgreeWithTheTableAndWithTheGrid) {
  const json& model = report_["levels"][0];
  const int w = model["input"]["width"], h = model["input"]["height"];
  const long object_pixels = model["input"]["object_pixels"];
  for (const char* energy : {"gradient", "paper"}) {
    const json& levels = model["energies"][energy]["levels"];
    ASSERT_EQ(levels.size(), 4u) << energy;
    const json& full = levels[0];
    ASSERT_EQ(full["label"], "full");
    // The plaque's pixel grid: a vertex per pixel, two triangles per quad.
    EXPECT_EQ(full["facets"].get<long>(), 2L * (w - 1) * (h - 1));
    EXPECT_EQ(full["vertices"].get<long>(), static_cast<long>(w) * h);
    // Each object vertex has 6 triangles, each counted by at most 3 of its vertices.
    EXPECT_GE(full["object_facets"].get<long>(), 2 * object_pixels);
    EXPECT_LE(full["object_facets"].get<long>(), 6 * object_pixels);
    for (const json& level : levels) {
      SCOPED_TRACE(std::string(energy) + " " + level["label"].get<std::string>());
      EXPECT_EQ(level["full_facets"], full["facets"]);
      // Binary STL: 80-byte header, a count, 50 bytes a triangle.
      EXPECT_EQ(level["sizes"]["stl_bytes"].get<long>(), 84 + 50 * level["facets"].get<long>());
      EXPECT_GT(level["sizes"]["ply_bytes"].get<long>(),
                12 * level["vertices"].get<long>() + 13 * level["facets"].get<long>());
      EXPECT_GT(level["seconds"].get<double>(), 0);
      // The library's own report of the run says the same.
      const json run = json::parse(read_text(*out_ / level["report"].get<std::string>()));
      EXPECT_EQ(run["mesh"]["facets"], level["facets"]);
    }
    for (std::size_t i = 1; i < levels.size(); ++i) {
      const json& level = levels[i];
      SCOPED_TRACE(std::string(energy) + " " + level["label"].get<std::string>());
      // Larger k, fewer facets.
      if (i > 1) {
        EXPECT_LT(level["facets"], levels[i - 1]["facets"]);
      }
      const json& d = level["dh"];
      EXPECT_GT(d["max"].get<double>(), 0);
      EXPECT_NEAR(d["max_relative"].get<double>(),
                  d["max"].get<double>() / d["diagonal"].get<double>(), 1e-12);
      EXPECT_LE(d["rms"].get<double>(), d["max"].get<double>());
      EXPECT_GT(level["dh_reverse"]["max"].get<double>(), 0);
      // The error-driven mesh: its vertices are pixel centres at the full relief's heights, so
      // Eq. 8 from them is zero; it has the facets asked for (or all the image needs).
      const json& e = level["error_mode"];
      EXPECT_LT(e["dh"]["max"].get<double>(), 1e-9);
      EXPECT_EQ(e["triangle_budget"], level["facets"]);
      EXPECT_LE(e["facets"].get<long>(), level["facets"].get<long>() + 1);
    }
  }
  // The error against full resolution is compare_with_full's (one level has both).
  const json& k59 = model["energies"]["gradient"]["levels"][2];
  ASSERT_TRUE(k59.contains("error_vs_full_by_compare_with_full"));
  for (const char* key : {"rms", "max", "p99", "rms_near_outline", "reference_range_px"})
    EXPECT_NEAR(k59["error_vs_full"][key].get<double>(),
                k59["error_vs_full_by_compare_with_full"][key].get<double>(), 1e-9)
        << key;
  // The table prints the JSON's facets: "| k=5/9 | facets | object facets |".
  for (const json& level : model["energies"]["gradient"]["levels"]) {
    const std::string cells = "| " + level["label"].get<std::string>() + " | " +
                              std::to_string(level["facets"].get<long>()) + " | " +
                              std::to_string(level["object_facets"].get<long>()) + " |";
    EXPECT_NE(markdown_.find(cells), std::string::npos) << cells;
  }
}

TEST_F(PaperReport, StyleTriangulationAndOutlineSections) {
  // Fig. 8: a larger delta makes a higher relief.
  const json& fig8 = report_["fig8"]["rows"];
  ASSERT_EQ(fig8.size(), 4u);
  for (std::size_t i = 1; i < fig8.size(); ++i)
    EXPECT_GT(fig8[i]["relief_height_px"], fig8[i - 1]["relief_height_px"]);
  // Fig. 9: beta = 1 flattens the relief away from the normals more than beta = 0.01.
  const json& fig9 = report_["fig9"]["rows"];
  ASSERT_EQ(fig9.size(), 4u);
  EXPECT_LT(fig9[0]["appearance_degrees"]["mean"], fig9[3]["appearance_degrees"]["mean"]);
  for (const json* rows : {&fig8, &fig9})
    for (const json& r : *rows)
      for (const char* picture : {"preview_front", "preview_oblique"})
        EXPECT_GT(fs::file_size(*out_ / r[picture].get<std::string>()), 100u);
  ASSERT_EQ(report_["fig3"]["rows"].size(), 4u);
  for (const json& r : report_["fig3"]["rows"])
    EXPECT_TRUE(fs::exists(*out_ / r["picture"].get<std::string>()));
  // The small-image section: the budget is met and the error mode has the same facet count.
  ASSERT_EQ(report_["outline"]["rows"].size(), 1u);
  const json& o = report_["outline"]["rows"][0];
  const double budget = o["budget"];
  EXPECT_NEAR(budget, 0.4 * o["full"]["facets"].get<double>(), 1.0);
  EXPECT_NEAR(o["adaptive"]["facets"].get<double>(), budget, 0.05 * budget);
  EXPECT_LE(o["error_mode"]["facets"].get<long>(), o["adaptive"]["facets"].get<long>() + 1);
  EXPECT_LT(o["error_mode"]["error_vs_full"]["rms"], o["adaptive"]["error_vs_full"]["rms"]);
  EXPECT_TRUE(fs::exists(*out_ / o["adaptive"]["heatmap"].get<std::string>()));
}

TEST(PaperReportAlone, WithoutModelsItSaysNothingWasMeasuredAndSucceeds) {
  const fs::path out = scratch("empty");
  ASSERT_EQ(run_paper("--data '" + (out / "no-such-data").string() + "'", out), 0);
  const json report = json::parse(read_text(out / "report.json"));
  EXPECT_TRUE(report["models_measured"].empty());
  EXPECT_GE(report["skipped"].size(), 7u);
  EXPECT_NE(read_text(out / "report.md").find("Nothing was measured"), std::string::npos);
  fs::remove_all(out);
  fs::remove(out.string() + ".log");
}

TEST(PaperReportAlone, OneSectionAloneAndBadArguments) {
  const fs::path out = scratch("only");
  ASSERT_EQ(run_paper("--smoke --only outline", out), 0);
  const json report = json::parse(read_text(out / "report.json"));
  EXPECT_TRUE(report.contains("outline"));
  EXPECT_FALSE(report.contains("levels"));
  EXPECT_FALSE(report.contains("fig8"));
  EXPECT_EQ(run_paper("--only nothing", out), 2);
  EXPECT_EQ(run_paper("--size", out), 2);
  fs::remove_all(out);
  fs::remove(out.string() + ".log");
}

}  // namespace

// The methods section (Table 1, Table 2, Fig. 11): every method made a relief of the same height
// on the smoke input, each has its time, appearance error and D_H against the paper's relief,
// the figure exists, and the paper's own numbers stand beside ours, labelled.
TEST_F(PaperReport, MethodsSectionHasEveryMethodAtTheSameHeight) {
  ASSERT_TRUE(report_.contains("methods"));
  const json& m = report_["methods"];
  ASSERT_EQ(m["models"].size(), 1u);
  const json& model = m["models"][0];
  const double height = model["relief_height_px"];
  EXPECT_NEAR(height, 0.05 * std::max(model["width"].get<int>(), model["height"].get<int>()), 1e-9);
  std::vector<std::string> names;
  for (const json& row : model["methods"]) {
    const std::string name = row["method"];
    names.push_back(name);
    SCOPED_TRACE(name);
    EXPECT_NEAR(row["z_max"].get<double>(), height, 1e-6 * height);
    EXPECT_GT(row["seconds"].get<double>(), 0);
    EXPECT_GT(row["facets"].get<long>(), 0);
    EXPECT_GT(row["appearance_degrees"]["pixels"].get<long>(), 0);
    if (name == "paper") {
      EXPECT_FALSE(row.contains("dh"));
      continue;
    }
    const json& dh = row["dh"];
    // Another method's relief differs from the paper's, but by less than its height.
    EXPECT_GT(dh["hausdorff_relative"].get<double>(), 0);
    EXPECT_LE(dh["hausdorff_relative"].get<double>() * dh["diagonal_px"].get<double>(),
              height * (1 + 1e-9));
    EXPECT_GE(dh["hausdorff_relative"].get<double>(), dh["to_paper_max_relative"].get<double>());
  }
  EXPECT_EQ(names, (std::vector<std::string>{"paper", "weyrich2007", "sun2009", "ji2014",
                                             "schuller2014"}));
  ASSERT_TRUE(m.contains("fig11"));
  EXPECT_TRUE(fs::exists(*out_ / m["fig11"]["picture"].get<std::string>()));
  EXPECT_NE(markdown_.find("## Table 1, Table 2 and Fig. 11"), std::string::npos);
  EXPECT_NE(markdown_.find("paper's Ji et al. [13]"), std::string::npos);
  EXPECT_EQ(report_["paper"]["table1"]["rows"][0]["values"][4], 31.74);
}
