// Adaptive-mesh benchmark (issue 3): a 1024 px normal image with real features (the armadillo
// from ../shared/data rendered as `basrelief render` does, or the synthetic medallion when the
// data is absent), built at k = 1/2, 5/9, 5/7 and at full resolution, as `basrelief relief` does
// (load, make_relief, write) through the library, each run in a forked child so that its peak
// memory is its own. Prints medians of the stage times, facets, peak memory, and the error
// against the full-resolution relief (one extra run per level with compare_with_full, not
// timed). "wall" adds the command's process start-up, measured apart, to the child's run.
//
//   bench_adaptive [--repeats N] [--model PATH] [--size N] [--energy gradient|paper]
#include <cstring>
#include <filesystem>

#include "bench_util.h"

namespace br = basrelief;

int run(int argc, char** argv) {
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
    else if (!std::strcmp(argv[i], "--energy") && i + 1 < argc &&
             (!std::strcmp(argv[i + 1], "gradient") || !std::strcmp(argv[i + 1], "paper")))
      energy = argv[++i];
    else {
      std::fprintf(stderr,
                   "usage: bench_adaptive [--repeats N] [--model PATH] [--size N] [--energy E]\n");
      return 2;
    }
  }
  const bench::TempDir dir;
  const std::string input = dir / "input.png", mesh = dir / "relief.ply";
  std::string source;
  if (std::filesystem::exists(model)) {
    bench::write_input(input, size, model);
    source = std::filesystem::path(model).lexically_normal().string() + " rendered at " +
             std::to_string(size) + " px";
  } else {
    bench::write_input(input, size);
    source = "synthetic medallion, " + std::to_string(size) + " px (no ../shared/data)";
  }
  const bench::StartUp start_up = bench::process_start_up(BASRELIEF_CLI, std::max(5, repeats));
  std::printf(
      "basrelief adaptive benchmark: %s; --energy %s, beta 0.1, delta 15, plaque, binary PLY;\n"
      "%d repeats, medians; machine: %ld cores\n"
      "In-process runs of the library (load, make_relief, write), each in a forked child; peak MB\n"
      "is the child's own. wall = the child's run + the command's start-up, %.3f s (median of\n"
      "`basrelief --version`, which peaks at %.0f MB)\n\n",
      source.c_str(), energy.c_str(), repeats, sysconf(_SC_NPROCESSORS_ONLN), start_up.seconds,
      static_cast<double>(start_up.peak_kb) / 1024.0);
  std::printf(
      "| mesh | facets | object facets | object ratio | features | distance | seeding | cvt | "
      "delaunay | assemble | factor | solve | write | total | wall | peak MB | RMS err | p99 err | "
      "max err |\n");
  std::printf(
      "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|--"
      "-:|\n");
  for (const std::string level : {"full", "1/2", "5/9", "5/7"}) {
    // As `basrelief relief INPUT -o MESH --energy E {--mesh full | --k K}` (beta and delta are
    // the library's defaults, which are the command's).
    br::ReliefOptions options;
    options.params.energy = energy == "paper" ? br::Energy::Paper : br::Energy::Gradient;
    if (level == "full")
      options.mesh = br::MeshMode::Full;
    else
      options.levels = {br::parse_density_level(level)};
    std::vector<bench::Sample> runs;
    for (int r = 0; r < repeats; ++r) runs.push_back(bench::run_relief(input, {}, options, mesh));
    auto med = [&](const char* stage) {
      std::vector<double> v;
      for (const auto& s : runs) v.push_back(s.at(stage));
      return bench::median(v);
    };
    std::vector<double> wall, peak;
    for (const auto& s : runs) {
      wall.push_back(s.wall + start_up.seconds);
      peak.push_back(static_cast<double>(s.peak_kb) / 1024.0);
    }
    std::string errors = "| - | - | -";
    double ratio = 1.0;
    if (level != "full") {
      ratio = runs[0].object_facet_ratio;
      br::ReliefOptions compare = options;
      compare.compare_with_full = true;
      const bench::Sample c = bench::run_relief(input, {}, compare, mesh);
      if (!c.error_vs_full || c.facets != runs[0].facets) {
        std::fprintf(stderr, "bench_adaptive: the comparison run differs from the timed runs\n");
        return 1;
      }
      const br::HeightError& e = *c.error_vs_full;
      char buf[128];
      std::snprintf(buf, sizeof buf, "| %.3f%% | %.2f%% | %.2f%%", 100 * e.rms, 100 * e.p99,
                    100 * e.max);
      errors = buf;
    }
    std::printf(
        "| %s | %ld | %ld | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | "
        "%.3f | %.3f | %.0f %s |\n",
        level == "full" ? "full" : ("k=" + level).c_str(), runs[0].facets, runs[0].object_facets,
        ratio, med("features"), med("distance"), med("seeding"), med("cvt"), med("delaunay"),
        med("assemble"), med("factor"), med("solve"), med("write"), med("total"),
        bench::median(wall), bench::median(peak), errors.c_str());
    std::fflush(stdout);
  }
  return 0;
}

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_adaptive: %s\n", e.what());
    return 1;
  }
}
