// basrelief_paper: the paper's Section 5 reproduced on the shared models (`make paper`).
//
//   basrelief_paper [--out DIR] [--data DIR] [--only SECTION,...] [--models FILE,...]
//                   [--size N] [--outline-size N] [--outline-fraction F] [--repeats N]
//                   [--picture-size N] [--smoke] [--invoked-as TEXT]
//
// Writes DIR/report.md, DIR/report.json (every number of the report), DIR/pictures/*.png and
// DIR/runs/*.json (the library's own report of every run). Sections: levels (Fig. 6, Fig. 1,
// Fig. 7 and the size claim), style (Fig. 8 and 9), triangulation (Fig. 3), outline (small
// images), methods (Tables 1 and 2, Fig. 11: the other methods). --smoke measures a tiny synthetic
// image instead of the shared models (the test). Exit status: 0 done (also when no model is there:
// the report says nothing was measured), 1 a measurement failed (the report says which), 2 bad
// arguments.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "basrelief/export.h"
#include "heap.h"
#include "paper.h"

namespace fs = std::filesystem;

namespace {

// The paper's own published figures, as printed in its text (../shared/paper/): the only
// numbers of the report that do not come from the run.
paper::Json published() {
  paper::Json p;
  p["fig6"] = {
      {"caption",
       "Figure 6: (b) without resampling 686k facets, 45.2 s; (c) k=1/2 400k, 30.8 s; (d) k=5/9 "
       "250k, 22.6 s; (e) k=5/7 150k, 10.2 s"},
      {"model",
       "not named in the text; its k = 5/9 time, 22.6 s, is Table 1's time for the Dragon "
       "(22.60 s)"},
      {"rows",
       {{{"label", "full"}, {"facets", 686000}, {"seconds", 45.2}},
        {{"label", "k=1/2"}, {"facets", 400000}, {"seconds", 30.8}},
        {{"label", "k=5/9"}, {"facets", 250000}, {"seconds", 22.6}},
        {{"label", "k=5/7"}, {"facets", 150000}, {"seconds", 10.2}}}}};
  p["table1_ours_seconds"] = {
      {"Buddha", 31.74}, {"Oldman", 15.31}, {"Dragon", 22.60}, {"Armadillo", 27.73}};
  p["size_claim"] = {{"text",
                      "each size of other bas-relief modeling results for Armadillo is about "
                      "64MB, while ours can be only 17MB"},
                     {"others_mb", 64},
                     {"ours_mb", 17}};
  // Table 1 (seconds) and Table 2 (D_H against the paper's relief), as printed; columns in the
  // paper's order.
  p["table1"] = {{"caption", "Table 1. Comparison of computational time (seconds)"},
                 {"columns",
                  {"Schüller et al. [26]", "Weyrich et al. [20]", "Sun et al. [12]",
                   "Ji et al. [13]", "Ours"}},
                 {"rows",
                  {{{"model", "Buddha"}, {"values", {56.84, 52.74, 45.63, 50.15, 31.74}}},
                   {{"model", "Oldman"}, {"values", {25.37, 21.92, 19.89, 20.54, 15.31}}},
                   {{"model", "Dragon"}, {"values", {40.14, 30.59, 25.67, 29.35, 22.60}}},
                   {{"model", "Armadillo"}, {"values", {46.21, 42.91, 29.65, 34.49, 27.73}}}}}};
  p["table2"] = {
      {"caption", "Table 2. Hausdorff distance (DH) for different methods"},
      {"columns",
       {"Schüller et al. [26]", "Weyrich et al. [20]", "Sun et al. [12]", "Ji et al. [13]"}},
      {"rows",
       {{{"model", "Angle"}, {"values", {0.1045, 0.1834, 0.1887, 0.1557}}},
        {{"model", "Feline"}, {"values", {0.1007, 0.1769, 0.1819, 0.1936}}},
        {{"model", "Armadillo"}, {"values", {0.1166, 0.2047, 0.1738, 0.2106}}}}}};
  p["fig11"] =
      "three models (not named in the caption); Schüller, Weyrich, Ji, Sun and ours; \"the output "
      "height of all results is 0.5\" (pictures only)";
  p["fig1"] = "horsewoman at k = 5/8, 5/9, 1/2 (pictures only)";
  p["fig3"] = "planar triangulations at k = 5/8, 5/9, 1/2 (pictures only)";
  p["fig7"] =
      "k = 1/2, 5/9, 5/7 against the relief without resampling, colour = distance divided by "
      "the bounding-box diagonal (pictures only, no numbers)";
  p["fig8"] = "Oldman, beta = 0.1, delta = 1, 6, 11, 16 (pictures only)";
  p["fig9"] = "Buddha, delta = 15, beta = 0.01, 0.1, 0.5, 1.0 (pictures only)";
  return p;
}

std::vector<std::string> split(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream in(text);
  for (std::string item; std::getline(in, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  char text[32];
  std::strftime(text, sizeof text, "%Y-%m-%d %H:%M:%S UTC", std::gmtime(&t));
  return text;
}

int usage(const char* why) {
  std::fprintf(stderr,
               "basrelief_paper: %s\n"
               "usage: basrelief_paper [--out DIR] [--data DIR] [--only SECTION,...] "
               "[--models FILE,...]\n"
               "         [--size N] [--outline-size N] [--outline-fraction F] [--repeats N]\n"
               "         [--picture-size N] [--smoke] [--invoked-as TEXT]\n"
               "sections: levels, style, triangulation, outline, methods\n",
               why);
  return 2;
}

// Removes what an earlier report left in the folder (only the report's own files).
void clear_previous(const fs::path& out) {
  std::error_code ignored;
  for (const char* name : {"report.md", "report.json"}) fs::remove(out / name, ignored);
  for (const char* name : {"pictures", "runs"}) fs::remove_all(out / name, ignored);
}

}  // namespace

int main(int argc, char** argv) {
  paper::Settings s;
  s.data = BASRELIEF_DATA_DIR;
  std::string command = argv[0];
  for (int i = 1; i < argc; ++i) command += std::string(" ") + argv[i];
  std::string invoked_as;
  bool smoke = false;
  std::optional<int> size, outline_size, repeats, picture_size;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(a + " needs a value");
      return argv[++i];
    };
    auto number = [&]() {
      const std::string v = value();
      char* end = nullptr;
      const long n = std::strtol(v.c_str(), &end, 10);
      if (*end || n < 1 || n > 16384) throw std::invalid_argument(a + " needs a number, not " + v);
      return static_cast<int>(n);
    };
    try {
      if (a == "--out") {
        s.out = value();
      } else if (a == "--data") {
        s.data = value();
      } else if (a == "--only") {
        for (const std::string& section : split(value())) {
          if (std::find(paper::kSections.begin(), paper::kSections.end(), section) ==
              paper::kSections.end())
            throw std::invalid_argument("unknown section '" + section + "'");
          s.only.insert(section);
        }
      } else if (a == "--models") {
        s.models = split(value());
      } else if (a == "--size") {
        size = number();
      } else if (a == "--outline-size") {
        outline_size = number();
      } else if (a == "--outline-fraction") {
        s.outline_fraction = std::atof(value().c_str());
        if (!(s.outline_fraction > 0 && s.outline_fraction <= 1))
          throw std::invalid_argument("--outline-fraction needs a number in (0, 1]");
      } else if (a == "--repeats") {
        repeats = number();
      } else if (a == "--picture-size") {
        picture_size = number();
      } else if (a == "--smoke") {
        smoke = true;
      } else if (a == "--invoked-as") {
        invoked_as = value();
      } else {
        throw std::invalid_argument("unknown argument '" + a + "'");
      }
    } catch (const std::invalid_argument& e) {
      return usage(e.what());
    }
  }
  // The smoke run: a synthetic image small enough for a unit test.
  s.smoke = smoke;
  s.size = size.value_or(smoke ? 96 : 1024);
  s.outline_size = outline_size.value_or(smoke ? 64 : 320);
  s.repeats = repeats.value_or(smoke ? 1 : 3);
  s.picture_size = picture_size.value_or(smoke ? 128 : 512);
  s.command = command;

  basrelief::cli::prepare_heap();  // as the command does, so that times are the command's
  const auto start = std::chrono::steady_clock::now();
  paper::Json doc;
  doc["schema"] = "basrelief-paper-report";
  doc["schema_version"] = 1;
  doc["environment"] = paper::environment();
  doc["run"] = {
      {"command", command},
      {"invoked_as", invoked_as},
      {"started", utc_now()},
      {"load_average_start", paper::load_average()},
      {"settings",
       {{"out", s.out},
        {"data", s.data},
        {"smoke", s.smoke},
        {"sections", s.only.empty() ? paper::kSections
                                    : std::vector<std::string>(s.only.begin(), s.only.end())},
        {"size", s.size},
        {"outline_size", s.outline_size},
        {"outline_fraction", s.outline_fraction},
        {"repeats", s.repeats},
        {"picture_size", s.picture_size},
        {"view",
         "RenderOptions defaults: front (camera on +z), up +y, orthographic, "
         "5% margin, smooth normals; size = the longest side"}}}};
  doc["paper"] = published();
  int status = 0;
  try {
    std::error_code ec;
    fs::create_directories(s.out, ec);
    if (ec) throw std::runtime_error("cannot make the folder '" + s.out + "': " + ec.message());
    clear_previous(s.out);
    doc.update(paper::measure(s));
    doc["run"]["seconds"] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    doc["run"]["load_average_end"] = paper::load_average();
    basrelief::write_text_file((fs::path(s.out) / "report.json").string(), doc.dump(2) + "\n");
    basrelief::write_text_file((fs::path(s.out) / "report.md").string(), paper::markdown(doc));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "basrelief_paper: %s\n", e.what());
    return 1;
  }
  if (doc["models_measured"].empty())
    std::fprintf(stderr, "basrelief_paper: no model found under %s/models: nothing was measured\n",
                 s.data.c_str());
  if (!doc["failures"].empty()) status = 1;
  std::fprintf(stderr, "basrelief_paper: wrote %s/report.md (%.0f s)\n", s.out.c_str(),
               doc["run"]["seconds"].get<double>());
  return status;
}
