// Adaptive-mesh benchmark (issue 3): a 1024 px normal image with real features (the armadillo
// from ../shared/data rendered by `basrelief render`, or the synthetic medallion when the data is
// absent), built at k = 1/2, 5/9, 5/7 and at full resolution, end to end through the command.
// Prints medians of the stage times, facets, peak memory, and the error against the
// full-resolution relief (one extra --compare-full run per level).
//
//   bench_adaptive [--repeats N] [--model PATH] [--size N] [--energy gradient|paper]
#include <cstring>
#include <filesystem>

#include "basrelief/io.h"
#include "basrelief/render.h"
#include "bench_util.h"

int main(int argc, char** argv) {
  int repeats = 3, size = 1024;
  std::string model = std::string(BASRELIEF_DATA_DIR) + "/models/armadillo.obj",
              energy = "gradient";
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--repeats") && i + 1 < argc)
      repeats = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--model") && i + 1 < argc)
      model = argv[++i];
    else if (!std::strcmp(argv[i], "--size") && i + 1 < argc)
      size = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--energy") && i + 1 < argc)
      energy = argv[++i];
    else {
      std::fprintf(stderr,
                   "usage: bench_adaptive [--repeats N] [--model PATH] [--size N] [--energy E]\n");
      return 2;
    }
  }
  const auto dir =
      std::filesystem::temp_directory_path() / ("basrelief-bench-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string input = (dir / "input.png").string(), report = (dir / "report.json").string();
  const std::string mesh = (dir / "relief.ply").string();
  std::string source;
  if (std::filesystem::exists(model)) {
    bench::run_cli(
        {"render", model, "-o", input, "--size", std::to_string(size), "--bits", "8", "-q"}, "");
    source = model + " rendered at " + std::to_string(size) + " px";
  } else {
    basrelief::save_normal_image(
        input, basrelief::render_analytic_normals(basrelief::medallion_scene(), size, size), 8);
    source = "synthetic medallion, " + std::to_string(size) + " px (no ../shared/data)";
  }
  std::printf(
      "basrelief adaptive benchmark: %s; --energy %s, beta 0.1, delta 15, plaque, binary PLY;\n"
      "%d repeats, medians; machine: %ld cores\n\n",
      source.c_str(), energy.c_str(), repeats, sysconf(_SC_NPROCESSORS_ONLN));
  std::printf(
      "| mesh | facets | object facets | object ratio | features | distance | seeding | cvt | "
      "delaunay | assemble | factor | solve | write | total | wall | peak MB | RMS err | p99 err | "
      "max err |\n");
  std::printf(
      "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|--"
      "-:|\n");
  for (const std::string level : {"full", "1/2", "5/9", "5/7"}) {
    std::vector<std::string> args = {"relief",   input,  "-o",       mesh,   "-q",
                                     "--energy", energy, "--report", report, "--no-compare-full"};
    if (level == "full") {
      args.insert(args.end(), {"--mesh", "full"});
    } else {
      args.insert(args.end(), {"--k", level});
    }
    std::vector<bench::Sample> runs;
    for (int r = 0; r < repeats; ++r) runs.push_back(bench::run_cli(args, report));
    auto med = [&](const char* stage) {
      std::vector<double> v;
      for (const auto& s : runs) v.push_back(s.seconds.count(stage) ? s.seconds.at(stage) : 0.0);
      return bench::median(v);
    };
    std::vector<double> wall, peak;
    for (const auto& s : runs) {
      wall.push_back(s.wall);
      peak.push_back(static_cast<double>(s.peak_kb) / 1024.0);
    }
    const nlohmann::json& m = runs[0].report["mesh"];
    std::string errors = "| - | - | -";
    double ratio = 1.0;
    if (level != "full") {
      ratio = m["object_facet_ratio"].get<double>();
      std::vector<std::string> compare = args;
      compare.push_back("--compare-full");
      const bench::Sample c = bench::run_cli(compare, report);
      const nlohmann::json& e = c.report["error_vs_full"];
      char buf[128];
      std::snprintf(buf, sizeof buf, "| %.3f%% | %.2f%% | %.2f%%", 100 * e["rms"].get<double>(),
                    100 * e["p99"].get<double>(), 100 * e["max"].get<double>());
      errors = buf;
    }
    std::printf(
        "| %s | %ld | %ld | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | "
        "%.3f | %.3f | %.0f %s |\n",
        level == "full" ? "full" : ("k=" + level).c_str(), runs[0].facets,
        m["object_facets"].get<long>(), ratio, med("features"), med("distance"), med("seeding"),
        med("cvt"), med("delaunay"), med("assemble"), med("factor"), med("solve"), med("write"),
        med("total"), bench::median(wall), bench::median(peak), errors.c_str());
    std::fflush(stdout);
  }
  std::filesystem::remove_all(dir);
  return 0;
}
