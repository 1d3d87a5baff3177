// Full-resolution benchmark (issue 2): for synthetic normal images of 512^2, 1024^2 and 2048^2
// pixels and beta = 0, 0.1, 1, runs the basrelief command end to end (as a user would, in a child
// process so that its peak memory is its own) and prints the median time of each stage over the
// repeats and the peak resident memory. A second table compares the solvers.
//
//   bench_full [--repeats N] [--sizes 512,1024,2048] [--no-solvers]
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "basrelief/io.h"
#include "basrelief/render.h"
#include "bench_util.h"

using bench::median;
using bench::run_cli;
using bench::Sample;

int main(int argc, char** argv) {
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
    } else if (!std::strcmp(argv[i], "--energy") && i + 1 < argc) {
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
  const auto dir =
      std::filesystem::temp_directory_path() / ("basrelief-bench-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string report = (dir / "report.json").string();
  const std::string mesh = (dir / "relief.ply").string();

  std::printf(
      "basrelief full-resolution benchmark: %d repeats, medians; synthetic medallion scene\n"
      "(8-bit RGBA PNG), plaque mesh, --energy %s, output binary PLY; machine: %ld cores\n\n",
      repeats, energy.c_str(), sysconf(_SC_NPROCESSORS_ONLN));
  std::printf(
      "| size | beta | facets | solver | iters | load | mesh | assemble | factor | solve | write | "
      "total | wall | peak MB |\n");
  std::printf("|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  std::map<int, std::string> inputs;
  for (int size : sizes) {
    const std::string input = (dir / ("scene-" + std::to_string(size) + ".png")).string();
    basrelief::save_normal_image(
        input, basrelief::render_analytic_normals(basrelief::medallion_scene(), size, size), 8);
    inputs[size] = input;
    for (double beta : {0.0, 0.1, 1.0}) {
      std::vector<Sample> runs;
      for (int r = 0; r < repeats; ++r)
        runs.push_back(
            run_cli({"relief", input, "-o", mesh, "--quiet", "--beta", std::to_string(beta),
                     "--report", report, "--mesh", "full", "--energy", energy},
                    report));
      auto med = [&](const std::string& stage) {
        std::vector<double> v;
        for (const auto& s : runs) v.push_back(s.seconds.at(stage));
        return median(v);
      };
      std::vector<double> wall, peak;
      for (const auto& s : runs) {
        wall.push_back(s.wall);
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
        for (const char* solver : {"mg", "dct", "direct"}) {
          std::vector<Sample> runs;
          for (int r = 0; r < repeats; ++r)
            runs.push_back(run_cli(
                {"relief", inputs[size], "-o", mesh, "--quiet", "--beta", std::to_string(beta),
                 "--solver", solver, "--report", report, "--mesh", "full", "--energy", energy},
                report));
          std::vector<double> a, f, s, fs, peak;
          for (const auto& x : runs) {
            a.push_back(x.seconds.at("assemble"));
            f.push_back(x.seconds.at("factor"));
            s.push_back(x.seconds.at("solve"));
            fs.push_back(x.seconds.at("factor") + x.seconds.at("solve"));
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
  std::filesystem::remove_all(dir);
  return 0;
}
