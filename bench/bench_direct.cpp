// Heightmaps straight to meshes (issue 11): `basrelief relief DEPTH --method direct --mesh error`
// on the 16-bit heightmaps `basrelief render --depth` makes of the shared models, at 1024 and
// 4096 px, for a few error bounds: triangles, the largest error reached and the time of each
// stage, in one table, with empty columns for a reference mesher (hmm) run on the same files.
// Then the depth-based methods at 1024 px, per model (the paper's Table 1 analogue). Each run is
// what the command does (load, make_relief, write) through the library, in a forked child.
//
//   bench_direct [--quick] [--keep DIR]
//     --quick   1024 px only, two models
//     --keep    write the heightmaps to DIR and keep them (to run another mesher on them)
#include <cstring>
#include <filesystem>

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

}  // namespace

int main(int argc, char** argv) {
  bool quick = false;
  std::string keep;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--quick")) {
      quick = true;
    } else if (!std::strcmp(argv[i], "--keep") && i + 1 < argc) {
      keep = argv[++i];
    } else {
      std::fprintf(stderr, "usage: bench_direct [--quick] [--keep DIR]\n");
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
        "Direct (heightmap to mesh): basrelief relief DEPTH.png --method direct --mesh error "
        "--max-error E%%, 16-bit heightmaps from basrelief render --depth; seconds are the "
        "library's stages in a forked child, wall includes its start and exit.\n\n");
    std::printf(
        "| model | px | max error asked | triangles | max error | load | mesh | write | total | "
        "wall | peak MB | hmm triangles | hmm max error | hmm s |\n");
    std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for (const std::string& m : present)
      for (int size : sizes)
        for (double bound : bounds) {
          const std::string depth = folder + "/" + m + "-" + std::to_string(size) + ".png";
          br::ReliefOptions options;
          options.method = br::Method::Direct;
          options.mesh = br::MeshMode::Error;
          options.max_error_fraction = bound;
          const Run r = run_depth(depth, options, tmp / "direct.stl");
          std::printf(
              "| %s | %d | %.2f%% | %ld | %.3f%% | %.3f | %.3f | %.3f | %.3f | %.3f | %ld | | | "
              "|\n",
              m.c_str(), size, 100 * bound, r.triangles, r.max_error_percent, at(r.seconds, "load"),
              at(r.seconds, "mesh"), at(r.seconds, "write"), at(r.seconds, "total"), r.wall,
              r.peak_kb / 1024);
          std::fflush(stdout);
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
