#pragma once
// Shared by the benchmarks: run the basrelief command in a child process (so its peak memory is
// its own, read with wait4) and read back its --report.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace bench {

struct Sample {
  std::map<std::string, double> seconds;
  double wall = 0;
  long peak_kb = 0;
  long facets = 0;
  int iterations = 0;
  std::string solver;
  nlohmann::json report;
};

inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Runs the CLI, waits with wait4 to get the child's own peak RSS.
inline Sample run_cli(const std::vector<std::string>& args, const std::string& report) {
  std::vector<char*> argv;
  std::string cli = BASRELIEF_CLI;
  argv.push_back(cli.data());
  std::vector<std::string> copy = args;
  for (auto& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  const auto start = std::chrono::steady_clock::now();
  const pid_t pid = fork();
  if (pid == 0) {
    execv(argv[0], argv.data());
    _exit(127);
  }
  int status = 0;
  rusage usage{};
  wait4(pid, &status, 0, &usage);
  Sample s;
  s.wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::fprintf(stderr, "bench: basrelief failed (status %d)\n", status);
    std::exit(1);
  }
  s.peak_kb = usage.ru_maxrss;
  if (report.empty()) return s;
  std::ifstream in(report);
  const nlohmann::json j = nlohmann::json::parse(in);
  for (const auto& [k, v] : j["seconds"].items()) s.seconds[k] = v.get<double>();
  s.report = j;
  s.facets = j["mesh"]["facets"].get<long>();
  s.iterations = j["solve"]["iterations"].get<int>();
  s.solver = j["solve"]["solver"].get<std::string>();
  return s;
}

}  // namespace bench
