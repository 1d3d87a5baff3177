// Full-resolution benchmark (issue 2): for synthetic normal images of 512^2, 1024^2 and 2048^2
// pixels and beta = 0, 0.1, 1, runs what `basrelief relief --mesh full` does (load, make_relief,
// write the mesh) through the library, each run in a forked child so that its peak memory is its
// own, and prints the median time of each stage over the repeats and the peak resident memory.
// "wall" is what a user of the command waits for: the child's run, fork to exit, plus the
// command's process start-up measured apart (median of `basrelief --version` runs), so that the
// command is run once per benchmark rather than once per configuration. A second table compares
// the solvers.
//
//   bench_full [--repeats N] [--sizes 512,1024,2048] [--energy gradient|paper] [--no-solvers]
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "bench_util.h"

namespace br = basrelief;
using bench::median;
using bench::Sample;

int run(int argc, char** argv) {
  int repeats = 3;
  std::vector<int> sizes = {512, 1024, 2048};
  bool solvers = true;
  std::string energy = "gradient";
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--repeats") && i + 1 < argc) {
      repeats = std::max(1, std::atoi(argv[++i]));
    } else if (!std::strcmp(argv[i], "--sizes") && i + 1 < argc) {
      sizes.clear();
      std::stringstream ss(argv[++i]);
      std::string part;
      while (std::getline(ss, part, ',')) sizes.push_back(std::stoi(part));
    } else if (!std::strcmp(argv[i], "--energy") && i + 1 < argc &&
               (!std::strcmp(argv[i + 1], "gradient") || !std::strcmp(argv[i + 1], "paper"))) {
      energy = argv[++i];
    } else if (!std::strcmp(argv[i], "--no-solvers")) {
      solvers = false;
    } else {
      std::fprintf(stderr,
                   "usage: bench_full [--repeats N] [--sizes 512,1024] [--energy gradient|paper] "
                   "[--no-solvers]\n");
      return 2;
    }
  }
  const bench::TempDir dir;
  const std::string mesh = dir / "relief.ply";
  const bench::StartUp start_up = bench::process_start_up(BASRELIEF_CLI, std::max(5, repeats));

  std::printf(
      "basrelief full-resolution benchmark: %d repeats, medians; synthetic medallion scene\n"
      "(8-bit RGBA PNG), plaque mesh, --energy %s, output binary PLY; machine: %ld cores\n"
      "In-process runs of the library (load, make_relief, write), each in a forked child; peak MB\n"
      "is the child's own. wall = the child's run + the command's start-up, %.3f s (median of\n"
      "`basrelief --version`, which peaks at %.0f MB: a command's process keeps those library\n"
      "pages, a forked child does not count them)\n\n",
      repeats, energy.c_str(), sysconf(_SC_NPROCESSORS_ONLN), start_up.seconds,
      static_cast<double>(start_up.peak_kb) / 1024.0);
  std::printf(
      "| size | beta | facets | solver | iters | load | mesh | assemble | factor | solve | write | "
      "total | wall | peak MB |\n");
  std::printf("|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");

  // As `basrelief relief INPUT -o MESH --mesh full --beta B --energy E [--solver S]`.
  auto options = [&](double beta, br::SolverKind solver) {
    br::ReliefOptions o;
    o.mesh = br::MeshMode::Full;
    o.params.beta = beta;
    o.params.energy = energy == "paper" ? br::Energy::Paper : br::Energy::Gradient;
    o.params.solver = solver;
    return o;
  };
  std::map<int, std::string> inputs;
  for (int size : sizes) {
    const std::string input = dir / ("scene-" + std::to_string(size) + ".png");
    bench::write_input(input, size);
    inputs[size] = input;
    for (double beta : {0.0, 0.1, 1.0}) {
      std::vector<Sample> runs;
      for (int r = 0; r < repeats; ++r)
        runs.push_back(bench::run_relief(input, {}, options(beta, br::SolverKind::Auto), mesh));
      auto med = [&](const std::string& stage) {
        std::vector<double> v;
        for (const auto& s : runs) v.push_back(s.at(stage));
        return median(v);
      };
      std::vector<double> wall, peak;
      for (const auto& s : runs) {
        wall.push_back(s.wall + start_up.seconds);
        peak.push_back(static_cast<double>(s.peak_kb) / 1024.0);
      }
      std::printf(
          "| %d | %g | %ld | %s | %d | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | "
          "%.0f |\n",
          size, beta, runs[0].facets, runs[0].solver.c_str(), runs[0].iterations, med("load"),
          med("mesh"), med("assemble"), med("factor"), med("solve"), med("write"), med("total"),
          median(wall), median(peak));
      std::fflush(stdout);
    }
  }

  if (solvers) {
    std::printf("\nSolvers on the same systems (factor = set-up; medians of %d):\n\n", repeats);
    std::printf(
        "| size | beta | solver | iters | assemble | factor | solve | factor+solve | peak MB |\n");
    std::printf("|---:|---:|---|---:|---:|---:|---:|---:|---:|\n");
    for (int size : sizes) {
      if (size > 1024) continue;  // the direct factorisation takes minutes beyond this
      for (double beta : {0.0, 0.1}) {
        for (br::SolverKind solver :
             {br::SolverKind::Multigrid, br::SolverKind::Dct, br::SolverKind::Direct}) {
          std::vector<Sample> runs;
          for (int r = 0; r < repeats; ++r)
            runs.push_back(bench::run_relief(inputs[size], {}, options(beta, solver), mesh));
          std::vector<double> a, f, s, fs, peak;
          for (const auto& x : runs) {
            a.push_back(x.at("assemble"));
            f.push_back(x.at("factor"));
            s.push_back(x.at("solve"));
            fs.push_back(x.at("factor") + x.at("solve"));
            peak.push_back(static_cast<double>(x.peak_kb) / 1024.0);
          }
          std::printf("| %d | %g | %s | %d | %.3f | %.3f | %.3f | %.3f | %.0f |\n", size, beta,
                      runs[0].solver.c_str(), runs[0].iterations, median(a), median(f), median(s),
                      median(fs), median(peak));
          std::fflush(stdout);
        }
      }
    }
  }
  return 0;
}

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_full: %s\n", e.what());
    return 1;
  }
}
