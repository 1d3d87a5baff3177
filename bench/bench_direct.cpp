// Heightmaps straight to meshes (issue 11): `basrelief relief DEPTH --method direct --mesh error`
// on the 16-bit heightmaps `basrelief render --depth` makes of the shared models, at 1024 and
// 4096 px, for two error bounds, against the reference heightmap mesher hmm (fogleman/hmm) when
// its binary is given: triangles, the largest error reached, CPU and wall time and peak memory
// of whole processes, medians of interleaved runs, in one table. Then the depth-based methods at
// 1024 px, per model, each run what the command does (load, make_relief, write) through the
// library in a forked child.
//
//   bench_direct [--quick] [--keep DIR] [--hmm PATH] [--repeats N]
//     --quick    1024 px only, two models
//     --keep     write the heightmaps to DIR and keep them
//     --hmm      hmm's binary (built from its public source outside this repository)
//     --repeats  runs of each process (default 3; the table gives medians)
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "basrelief/geometry.h"
#include "bench_util.h"

namespace br = basrelief;

namespace {

struct Run {
  long triangles = 0;
  double max_error_percent = 0;
  std::map<std::string, double> seconds;
  double wall = 0;
  long peak_kb = 0;
};

// load_depth_image, make_relief, write_mesh: what the command does, in a child.
Run run_depth(const std::string& input, const br::ReliefOptions& options, const std::string& mesh) {
  const bench::ChildResult child = bench::run_in_child([&] {
    const auto start = bench::Clock::now();
    const br::DepthImage depth = br::load_depth_image(input);
    const double load = bench::seconds_since(start);
    const br::ReliefResult result = br::make_relief(depth, options);
    const auto write_start = bench::Clock::now();
    br::write_mesh(mesh, result.levels.front().relief);
    const double write = bench::seconds_since(write_start);
    const br::ReliefLevel& level = result.levels.front();
    nlohmann::json j;
    j["triangles"] = level.stats.facets;
    j["max_error_percent"] =
        level.error_mesh.height_range_px > 0
            ? 100.0 * level.error_mesh.max_error_px / level.error_mesh.height_range_px
            : 0.0;
    std::map<std::string, double> seconds = {{"load", load}};
    for (const auto* times : {&result.seconds, &level.seconds})
      for (const auto& [stage, s] : *times) seconds[stage] = s;
    seconds["write"] = write;
    seconds["total"] = bench::seconds_since(start);
    j["seconds"] = seconds;
    return j.dump();
  });
  const nlohmann::json j = nlohmann::json::parse(child.text);
  Run r;
  r.triangles = j.at("triangles").get<long>();
  r.max_error_percent = j.at("max_error_percent").get<double>();
  r.seconds = j.at("seconds").get<std::map<std::string, double>>();
  r.wall = child.wall;
  r.peak_kb = child.peak_kb;
  return r;
}

double at(const std::map<std::string, double>& m, const std::string& key) {
  const auto it = m.find(key);
  return it == m.end() ? 0.0 : it->second;
}

// The largest |mesh - heights| over the pixel centres, in percent of the height range, of an STL
// that hmm wrote from `depth`: hmm puts pixel (c, r) at (c, H - 1 - r) and its z is the grey
// value over 65535 times its -z.
double hmm_max_error_percent(const std::string& stl, const br::DepthImage& depth, double z_scale) {
  br::ReliefMesh mesh = br::read_mesh(stl);
  mesh.vertices.col(0).array() += 0.5;
  mesh.vertices.col(1).array() += 0.5;
  mesh.vertices.col(2) /= z_scale;
  const float top = *std::max_element(depth.heights.begin(), depth.heights.end());
  const std::vector<double> z =
      br::sample_heights_at_pixels(mesh, depth.width, depth.height, std::nan(""));
  double worst = 0;
  for (std::size_t i = 0; i < z.size(); ++i)
    worst = std::max(worst, std::isnan(z[i]) ? 1.0 : std::abs(z[i] - depth.heights[i] / top));
  return 100 * worst;
}

long stl_triangles(const std::string& stl) {
  return static_cast<long>((std::filesystem::file_size(stl) - 84) / 50);
}

}  // namespace

int main(int argc, char** argv) {
  bool quick = false;
  std::string keep, hmm;
  int repeats = 3;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--quick")) {
      quick = true;
    } else if (!std::strcmp(argv[i], "--keep") && i + 1 < argc) {
      keep = argv[++i];
    } else if (!std::strcmp(argv[i], "--hmm") && i + 1 < argc) {
      hmm = argv[++i];
    } else if (!std::strcmp(argv[i], "--repeats") && i + 1 < argc) {
      repeats = std::max(1, std::atoi(argv[++i]));
    } else {
      std::fprintf(stderr,
                   "usage: bench_direct [--quick] [--keep DIR] [--hmm PATH] [--repeats N]\n");
      return 2;
    }
  }
  const std::string models_dir = std::string(BASRELIEF_DATA_DIR) + "/models";
  std::vector<std::string> models = {"armadillo", "dragon", "lucy", "nefertiti-lowres"};
  if (quick) models.resize(2);
  std::vector<std::string> present;
  for (const std::string& m : models)
    if (std::filesystem::exists(models_dir + "/" + m + ".obj")) present.push_back(m);
  if (present.empty()) {
    std::printf("bench_direct: no shared models in %s; nothing to measure\n", models_dir.c_str());
    return 0;
  }
  bench::TempDir tmp;
  const std::string folder = keep.empty() ? tmp.path.string() : keep;
  std::filesystem::create_directories(folder);
  const std::vector<int> sizes = quick ? std::vector<int>{1024} : std::vector<int>{1024, 4096};
  const std::vector<double> bounds = {0.005, 0.001};  // of the height range: hmm's -e 0.005, 0.001

  try {
    // The heightmaps, made by the command as a user makes them.
    for (const std::string& m : present)
      for (int size : sizes) {
        const std::string depth = folder + "/" + m + "-" + std::to_string(size) + ".png";
        const std::string command = std::string(BASRELIEF_CLI) + " render " + models_dir + "/" + m +
                                    ".obj -o " + folder + "/normals.png --size " +
                                    std::to_string(size) + " --depth " + depth + " -q";
        if (std::system(command.c_str()) != 0) throw std::runtime_error("'" + command + "' failed");
      }
    std::filesystem::remove(folder + "/normals.png");

    std::printf(
        "Heightmap to mesh: `basrelief relief DEPTH.png --method direct --mesh error --max-error "
        "E%% --units px -o OUT.stl` (data-dependent diagonals, the default; and with "
        "--triangulation delaunay) against `hmm DEPTH.png OUT.stl -e E/100 -z 100`%s, on the "
        "16-bit heightmaps of basrelief render --depth. Whole processes, medians of %d "
        "interleaved runs; max error over all pixel centres in %% of the height range.\n\n",
        hmm.empty() ? " (not run: no --hmm)" : "", repeats);
    std::printf(
        "| model | px | max error asked | triangles | Delaunay triangles | hmm triangles | max "
        "error | hmm max error | CPU s | Delaunay CPU s | hmm CPU s | wall s | hmm wall s | peak "
        "MB | hmm peak MB |\n");
    std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    const std::string report = tmp / "report.json", out = tmp / "out.stl";
    for (const std::string& m : present)
      for (int size : sizes) {
        const std::string depth_path = folder + "/" + m + "-" + std::to_string(size) + ".png";
        const br::DepthImage depth = br::load_depth_image(depth_path);
        for (double bound : bounds) {
          char percent[32], fraction[32];
          std::snprintf(percent, sizeof percent, "%g%%", 100 * bound);
          std::snprintf(fraction, sizeof fraction, "%g", bound);
          auto ours = [&](const char* triangulation) {
            return std::vector<std::string>{
                BASRELIEF_CLI, "relief",  depth_path,    "--method", "direct",
                "--mesh",      "error",   "--max-error", percent,    "--triangulation",
                triangulation, "--units", "px",          "-o",       out,
                "-q"};
          };
          // The counts from one run with a report (not timed: the report measures more).
          std::vector<std::string> with_report = ours("data");
          with_report.insert(with_report.end(), {"--report", report});
          bench::run_process(with_report);
          std::ifstream in(report);
          const nlohmann::json j = nlohmann::json::parse(in);
          const long triangles = j.at("mesh").at("facets").get<long>();
          const double max_error = j.at("mesh").at("max_error_percent_of_height").get<double>();
          std::vector<bench::ProcessRun> data_runs, delaunay_runs, hmm_runs;
          long delaunay_triangles = 0, hmm_triangles = 0;
          double hmm_error = 0;
          for (int run = 0; run < repeats; ++run) {
            data_runs.push_back(bench::run_process(ours("data")));
            delaunay_runs.push_back(bench::run_process(ours("delaunay")));
            delaunay_triangles = stl_triangles(out);
            if (!hmm.empty()) {
              hmm_runs.push_back(
                  bench::run_process({hmm, depth_path, out, "-e", fraction, "-z", "100", "-q"}));
              hmm_triangles = stl_triangles(out);
              if (run == 0) hmm_error = hmm_max_error_percent(out, depth, 100);
            }
          }
          const bench::ProcessRun a = bench::medians(data_runs), d = bench::medians(delaunay_runs);
          std::printf("| %s | %d | %.2f%% | %ld | %ld | ", m.c_str(), size, 100 * bound, triangles,
                      delaunay_triangles);
          if (hmm.empty()) {
            std::printf("– | %.3f%% | – | %.2f | %.2f | – | %.2f | – | %ld | – |\n", max_error,
                        a.cpu, d.cpu, a.wall, a.peak_kb / 1024);
          } else {
            const bench::ProcessRun h = bench::medians(hmm_runs);
            std::printf("%ld | %.3f%% | %.3f%% | %.2f | %.2f | %.2f | %.2f | %.2f | %ld | %ld |\n",
                        hmm_triangles, max_error, hmm_error, a.cpu, d.cpu, h.cpu, a.wall, h.wall,
                        a.peak_kb / 1024, h.peak_kb / 1024);
          }
          std::fflush(stdout);
        }
      }

    std::printf(
        "\nMethods at 1024 px (full grid mesh, as the methods are usually compared): seconds of "
        "the method's own stage and of the whole run (load to written mesh); paper = the paper's "
        "pipeline on the depth's normals, adaptive mesh.\n\n");
    std::printf("| model | method | method s | total s | wall s | peak MB | triangles |\n");
    std::printf("|---|---|---:|---:|---:|---:|---:|\n");
    for (const std::string& m : present) {
      const std::string depth = folder + "/" + m + "-1024.png";
      for (br::Method method :
           {br::Method::Direct, br::Method::Weyrich2007, br::Method::Sun2009, br::Method::Paper}) {
        br::ReliefOptions options;
        options.method = method;
        options.mesh = method == br::Method::Paper ? br::MeshMode::Adaptive : br::MeshMode::Full;
        const Run r = run_depth(depth, options, tmp / "method.stl");
        const double own = method == br::Method::Paper
                               ? at(r.seconds, "features") + at(r.seconds, "distance") +
                                     at(r.seconds, "resample") + at(r.seconds, "assemble") +
                                     at(r.seconds, "factor") + at(r.seconds, "solve")
                               : at(r.seconds, br::method_name(method));
        std::printf("| %s | %s | %.3f | %.3f | %.3f | %ld | %ld |\n", m.c_str(),
                    br::method_name(method), own, at(r.seconds, "total"), r.wall, r.peak_kb / 1024,
                    r.triangles);
        std::fflush(stdout);
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_direct: %s\n", e.what());
    return 1;
  }
  return 0;
}
