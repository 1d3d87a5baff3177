#pragma once
// Shared by the benchmarks: run the library's pipeline in a forked child process (fork, no exec)
// so that each measured run's peak memory is its own (read with wait4), and send its figures
// back to the parent through a pipe.
//
// The parent never calls the library itself: OpenMP's and Embree's thread pools do not survive
// a fork, and anything the parent allocated would count in every child's peak memory. So inputs
// are prepared in children too (run_in_child), and the parent only forks, reads and prints.
#include <fcntl.h>
#include <malloc.h>
#include <spawn.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <functional>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include "basrelief/export.h"
#include "basrelief/io.h"
#include "basrelief/pipeline.h"
#include "heap.h"

namespace bench {

using Clock = std::chrono::steady_clock;

inline double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// A fresh folder for a benchmark's files, removed when the benchmark ends (also on an error).
struct TempDir {
  std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("basrelief-bench-" + std::to_string(::getpid()));
  TempDir() { std::filesystem::create_directories(path); }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string operator/(const std::string& name) const { return (path / name).string(); }
};

// How a child ended, for an error message.
inline std::string exit_text(int status) {
  if (WIFEXITED(status)) return "exited with status " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) return "was killed by signal " + std::to_string(WTERMSIG(status));
  return "ended with wait status " + std::to_string(status);
}

// The figures of one level of one run, as the tables need them.
struct Sample {
  // Stage seconds in the report's terms: "load", the library's StageTimes (shared stages, then
  // the level's), "write" and "total" (from before the load to after the write, as the CLI's).
  std::map<std::string, double> seconds;
  double wall = 0;   // Fork to reaped: the run, the child's start and its exit. Set by the parent.
  long peak_kb = 0;  // The child's peak resident set (wait4). Set by the parent.
  long facets = 0, object_facets = 0;
  double object_facet_ratio = 0;
  int iterations = 0;
  std::string solver;
  std::optional<basrelief::HeightError> error_vs_full;

  double at(const std::string& stage) const {
    const auto it = seconds.find(stage);
    return it == seconds.end() ? 0.0 : it->second;
  }
};

inline nlohmann::json to_json(const Sample& s) {
  nlohmann::json j = {{"seconds", s.seconds},
                      {"facets", s.facets},
                      {"object_facets", s.object_facets},
                      {"object_facet_ratio", s.object_facet_ratio},
                      {"iterations", s.iterations},
                      {"solver", s.solver}};
  if (s.error_vs_full)
    j["error_vs_full"] = {{"rms", s.error_vs_full->rms},
                          {"p99", s.error_vs_full->p99},
                          {"max", s.error_vs_full->max}};
  return j;
}

inline Sample sample_from_json(const nlohmann::json& j) {
  Sample s;
  s.seconds = j.at("seconds").get<std::map<std::string, double>>();
  s.facets = j.at("facets").get<long>();
  s.object_facets = j.at("object_facets").get<long>();
  s.object_facet_ratio = j.at("object_facet_ratio").get<double>();
  s.iterations = j.at("iterations").get<int>();
  s.solver = j.at("solver").get<std::string>();
  if (j.contains("error_vs_full")) {
    basrelief::HeightError e;
    e.rms = j["error_vs_full"].at("rms").get<double>();
    e.p99 = j["error_vs_full"].at("p99").get<double>();
    e.max = j["error_vs_full"].at("max").get<double>();
    s.error_vs_full = e;
  }
  return s;
}

using basrelief::cli::prepare_heap;  // app/heap.h: the command's own heap set-up

// Runs `work` in a forked child and returns the text it produced, its wall time (fork to reaped)
// and its peak RSS. A child that throws prints its message; then, as when it dies, this throws
// std::runtime_error: a figure from a failed run would be a wrong figure.
struct ChildResult {
  std::string text;
  double wall = 0;
  long peak_kb = 0;
};

inline ChildResult run_in_child(const std::function<std::string()>& work) {
  std::fflush(nullptr);  // else the child's buffered copy of stdout could be printed twice
  int fd[2];
  if (::pipe(fd) != 0) throw std::system_error(errno, std::generic_category(), "pipe");
  const auto start = Clock::now();
  const pid_t pid = ::fork();
  if (pid < 0) {
    const int error = errno;
    ::close(fd[0]);
    ::close(fd[1]);
    throw std::system_error(error, std::generic_category(), "fork");
  }
  if (pid == 0) {
    ::close(fd[0]);
    int code = 0;
    try {
      prepare_heap();
      const std::string text = work();
      for (std::size_t done = 0; done < text.size();) {
        const ssize_t n = ::write(fd[1], text.data() + done, text.size() - done);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) {
          code = 3;
          break;
        }
        done += static_cast<std::size_t>(n);
      }
    } catch (const std::exception& e) {
      std::fprintf(stderr, "bench: in the child: %s\n", e.what());
      code = 1;
    }
    ::close(fd[1]);
    std::fflush(stderr);
    ::_exit(code);  // no atexit handlers or static destructors of the parent's state
  }
  ::close(fd[1]);
  ChildResult out;
  char buffer[1 << 16];
  for (;;) {
    const ssize_t n = ::read(fd[0], buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    out.text.append(buffer, static_cast<std::size_t>(n));
  }
  ::close(fd[0]);
  int status = 0;
  rusage usage{};
  while (::wait4(pid, &status, 0, &usage) < 0 && errno == EINTR) {
  }
  out.wall = seconds_since(start);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw std::runtime_error("a run in a child process failed: it " + exit_text(status));
  out.peak_kb = usage.ru_maxrss;
  return out;
}

// The figures of level `index` of a result, with the stages before and after make_relief.
inline Sample sample_of(const basrelief::ReliefResult& result, std::size_t index,
                        const basrelief::StageTimes& before, const basrelief::StageTimes& after) {
  const basrelief::ReliefLevel& level = result.levels.at(index);
  Sample s;
  for (const auto* times : {&before, &result.seconds, &level.seconds, &after})
    for (const auto& [stage, seconds] : *times) s.seconds[stage] = seconds;
  s.facets = static_cast<long>(level.stats.facets);
  s.object_facets = static_cast<long>(level.stats.object_facets);
  s.object_facet_ratio = level.stats.object_facet_ratio;
  s.iterations = level.solve.iterations;
  s.solver = level.solve.solver;
  s.error_vs_full = level.error_vs_full;
  return s;
}

// What `basrelief relief INPUT -o MESH` does, in a child: load the image, make_relief, write the
// first level's mesh; "load", "write" and "total" timed as the command times them.
inline Sample run_relief(const std::string& input, const basrelief::LoadOptions& load,
                         const basrelief::ReliefOptions& options, const std::string& mesh) {
  const ChildResult child = run_in_child([&] {
    const auto start = Clock::now();
    const basrelief::NormalImage image = basrelief::load_normal_image(input, load);
    const double load_seconds = seconds_since(start);
    const basrelief::ReliefResult result = basrelief::make_relief(image, options);
    const auto write_start = Clock::now();
    basrelief::write_mesh(mesh, result.levels.front().relief);
    const double write_seconds = seconds_since(write_start);
    return to_json(sample_of(result, 0, {{"load", load_seconds}},
                             {{"write", write_seconds}, {"total", seconds_since(start)}}))
        .dump();
  });
  Sample s = sample_from_json(nlohmann::json::parse(child.text));
  s.wall = child.wall;
  s.peak_kb = child.peak_kb;
  return s;
}

// What a command-line run costs beyond its own work: fork, exec, the dynamic loader's 140 shared
// libraries, static initialisation and exit, from `repeats` runs of `command --version` (medians).
// Its peak memory is stated beside the children's because a forked child does not count the
// library pages its parent touched (fork copies no page tables of file mappings): a command's
// process peaks higher than the child doing the same work by about the pages of its start-up.
struct StartUp {
  double seconds = 0;
  long peak_kb = 0;
};

inline StartUp process_start_up(const std::string& command, int repeats) {
  std::vector<double> t, peak;
  for (int i = 0; i < repeats; ++i) {
    std::fflush(nullptr);
    const auto start = Clock::now();
    const pid_t pid = ::fork();
    if (pid < 0) throw std::system_error(errno, std::generic_category(), "fork");
    if (pid == 0) {
      if (!std::freopen("/dev/null", "w", stdout)) ::_exit(126);
      ::execl(command.c_str(), command.c_str(), "--version", static_cast<char*>(nullptr));
      ::_exit(127);
    }
    int status = 0;
    rusage usage{};
    while (::wait4(pid, &status, 0, &usage) < 0 && errno == EINTR) {
    }
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
      throw std::runtime_error("'" + command + " --version' " + exit_text(status));
    t.push_back(seconds_since(start));
    peak.push_back(static_cast<double>(usage.ru_maxrss));
  }
  return {median(t), static_cast<long>(median(peak))};
}

// A whole process, as a user runs it: `argv` with stdout and stderr to /dev/null; its wall
// time, CPU time (user + system) and peak resident memory.
struct ProcessRun {
  double wall = 0;
  double cpu = 0;
  long peak_kb = 0;
};

inline ProcessRun run_process(const std::vector<std::string>& argv) {
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  std::fflush(nullptr);
  posix_spawn_file_actions_t quiet;
  posix_spawn_file_actions_init(&quiet);
  posix_spawn_file_actions_addopen(&quiet, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&quiet, STDERR_FILENO, "/dev/null", O_WRONLY, 0);
  // posix_spawn (vfork-like), not fork: a forked child first copies the bench's page tables, a
  // cost the command does not have when a shell starts it.
  const auto start = Clock::now();
  pid_t pid = 0;
  const int spawned = ::posix_spawn(&pid, args[0], &quiet, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&quiet);
  if (spawned != 0)
    throw std::system_error(spawned, std::generic_category(), "posix_spawn " + argv.front());
  int status = 0;
  rusage usage{};
  while (::wait4(pid, &status, 0, &usage) < 0 && errno == EINTR) {
  }
  ProcessRun run;
  run.wall = seconds_since(start);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw std::runtime_error("'" + argv.front() + "' " + exit_text(status));
  run.cpu = static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
            1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
  // Linux counts into it the peak of what the child was before its exec (here the bench, 4 MB
  // when the start-up rows run): a bound from above for the smallest commands.
  run.peak_kb = usage.ru_maxrss;
  return run;
}

// The medians of each figure of several runs of one process (each figure on its own).
inline ProcessRun medians(const std::vector<ProcessRun>& runs) {
  std::vector<double> wall, cpu, peak;
  for (const ProcessRun& r : runs) {
    wall.push_back(r.wall);
    cpu.push_back(r.cpu);
    peak.push_back(static_cast<double>(r.peak_kb));
  }
  return {median(wall), median(cpu), static_cast<long>(median(peak))};
}

// A normal image written to `path` as 8-bit PNG, made in a child: `basrelief render MODEL -o
// PATH --size SIZE --bits 8` when `model` is given, else the synthetic medallion scene.
inline void write_input(const std::string& path, int size, const std::string& model = {}) {
  run_in_child([&] {
    basrelief::NormalImage image;
    if (model.empty()) {
      image = basrelief::render_analytic_normals(basrelief::medallion_scene(), size, size);
    } else {
      basrelief::RenderOptions view;
      view.size = size;
      image = basrelief::render_model(basrelief::read_mesh(model), view).image;
    }
    basrelief::save_normal_image(path, image, 8);
    return std::string();
  });
}

}  // namespace bench
