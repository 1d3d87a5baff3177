// `basrelief batch INPUT... --out-dir DIR [relief options] [--jobs N]`: the relief command once per
// input, each in a child process of its own (a crash, an out-of-memory kill or a bad file stops
// that input only, and --jobs runs several at once), then a table of what became of each.

#include <fcntl.h>
#include <poll.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "basrelief/types.h"
#include "cli.h"
#include "relief_command.h"

namespace basrelief::cli {

namespace br = basrelief;
namespace fs = std::filesystem;

namespace {

struct BatchCommand {
  std::vector<std::string> inputs;
  std::string out_dir;
  int jobs = 1;
  std::shared_ptr<ReliefCommand> relief = make_relief_command();
};

struct Job {
  std::string input, name, mesh, report;
  // When done:
  int exit_code = -1;
  std::string err;  // the child's stderr
  double seconds = 0;
};

std::string key_of(const std::string& path) {
  std::error_code ec;
  const fs::path p = fs::weakly_canonical(fs::absolute(path, ec), ec);
  return ec ? fs::absolute(path).lexically_normal().string() : p.string();
}

// Output names after the inputs: the file's stem, with as many of its folders in front as it
// takes to tell inputs of the same stem apart (diligent/cow/normal_map.png -> cow-normal_map).
std::vector<std::string> output_names(const std::vector<std::string>& inputs) {
  std::vector<std::vector<std::string>> parts;  // stem first, then the folders upwards
  for (const std::string& input : inputs) {
    std::vector<std::string> p = {fs::path(input).stem().string()};
    for (fs::path folder = fs::absolute(input).lexically_normal().parent_path();
         folder.has_filename(); folder = folder.parent_path())
      p.push_back(folder.filename().string());
    parts.push_back(std::move(p));
  }
  std::vector<std::size_t> depth(inputs.size(), 1);
  auto name = [&](std::size_t i) {
    std::string n;
    for (std::size_t k = std::min(depth[i], parts[i].size()); k-- > 0;)
      n += (n.empty() ? "" : "-") + parts[i][k];
    return n;
  };
  for (bool changed = true; changed;) {
    changed = false;
    std::map<std::string, std::vector<std::size_t>> by_name;
    for (std::size_t i = 0; i < inputs.size(); ++i) by_name[name(i)].push_back(i);
    for (const auto& [n, same] : by_name) {
      if (same.size() < 2) continue;
      for (std::size_t i : same)
        if (depth[i] < parts[i].size()) {
          ++depth[i];
          changed = true;
        }
    }
  }
  std::vector<std::string> names;
  for (std::size_t i = 0; i < inputs.size(); ++i) names.push_back(name(i));
  return names;
}

// Plans every output before any work: the folder, the names, nothing that overwrites an input.
std::vector<Job> plan(const BatchCommand& cmd) {
  const std::vector<std::string> single = single_path_options(*cmd.relief);
  if (!single.empty())
    throw br::InvalidInputError(single.front() + " names one file; batch writes DIR/NAME" +
                                mesh_extension(*cmd.relief) + " and DIR/NAME.json for each input");
  if (cmd.jobs < 1 || cmd.jobs > 64) throw br::InvalidInputError("--jobs must be in [1, 64]");
  std::error_code ec;
  if (fs::exists(cmd.out_dir, ec) && !fs::is_directory(cmd.out_dir, ec))
    throw br::IOError("--out-dir '" + cmd.out_dir + "' is a file, not a folder");
  std::map<std::string, std::string> seen;
  for (const std::string& input : cmd.inputs) {
    const auto [it, fresh] = seen.emplace(key_of(input), input);
    if (!fresh) throw br::InvalidInputError("'" + input + "' is given twice");
  }
  const std::vector<std::string> names = output_names(cmd.inputs);
  std::vector<Job> jobs;
  std::set<std::string> outputs;
  for (std::size_t i = 0; i < cmd.inputs.size(); ++i) {
    Job job;
    job.input = cmd.inputs[i];
    job.name = names[i];
    job.mesh = (fs::path(cmd.out_dir) / (names[i] + mesh_extension(*cmd.relief))).string();
    job.report = (fs::path(cmd.out_dir) / (names[i] + ".json")).string();
    for (const std::string* out : {&job.mesh, &job.report}) {
      const std::string key = key_of(*out);
      if (seen.count(key))
        throw br::InvalidInputError("the output '" + *out + "' would overwrite the input '" +
                                    seen.at(key) + "'");
      if (!outputs.insert(key).second)
        throw br::InvalidInputError("two inputs would both write '" + *out + "'");
    }
    jobs.push_back(std::move(job));
  }
  fs::create_directories(cmd.out_dir, ec);
  if (ec) throw br::IOError("cannot make --out-dir '" + cmd.out_dir + "': " + ec.message());
  return jobs;
}

struct Running {
  pid_t pid = -1;
  int fd = -1;
  std::size_t job = 0;
  Clock::time_point start;
};

// Forks a child that runs the relief command on one input, its stderr into a pipe.
Running start(const BatchCommand& cmd, std::vector<Job>& jobs, std::size_t index) {
  Running r;
  r.job = index;
  r.start = Clock::now();
  int fds[2];
  if (::pipe(fds) != 0)
    throw br::IOError(std::string("cannot start a job: ") + std::strerror(errno));
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    throw br::IOError(std::string("cannot start a job: ") + std::strerror(errno));
  }
  if (pid == 0) {
    ::close(fds[0]);
    ::dup2(fds[1], STDERR_FILENO);
    ::close(fds[1]);
    // Nothing of a child reaches stdout, which holds the batch's table.
    const int null = ::open("/dev/null", O_WRONLY);
    if (null >= 0) ::dup2(null, STDOUT_FILENO);
    const Job& job = jobs[index];
    const int code = run_with_exit_codes(
        [&] { return run_relief_for(*cmd.relief, job.input, job.mesh, job.report); });
    std::fflush(nullptr);
    ::_exit(code);
  }
  ::close(fds[1]);
  r.pid = pid;
  r.fd = fds[0];
  return r;
}

void finish(Running& r, Job& job) {
  int status = 0;
  while (::waitpid(r.pid, &status, 0) < 0 && errno == EINTR) {
  }
  job.seconds = seconds_since(r.start);
  if (WIFEXITED(status)) {
    job.exit_code = WEXITSTATUS(status);
  } else {
    job.exit_code = 1;
    job.err += "basrelief: the run was stopped by signal " +
               std::to_string(WIFSIGNALED(status) ? WTERMSIG(status) : 0) + "\n";
  }
}

// The last line of a child's stderr that says why it failed.
std::string failure_of(const Job& job) {
  std::string last;
  std::size_t start = 0;
  while (start < job.err.size()) {
    const std::size_t end = job.err.find('\n', start);
    const std::string line = job.err.substr(start, end - start);
    if (line.rfind("basrelief: ", 0) == 0) last = line.substr(11);
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return last.empty() ? "exit code " + std::to_string(job.exit_code) : last;
}

std::string number(double v, int digits = 4) {
  char text[32];
  std::snprintf(text, sizeof text, "%.*g", digits, v);
  return text;
}

// One row of the table from the input's report: triangles written, relief height, seconds.
std::vector<std::string> row_of(const Job& job) {
  if (job.exit_code != 0)
    return {job.input, "failed", "", "", number(job.seconds, 3), failure_of(job)};
  std::string triangles, height;
  try {
    std::ifstream in(job.report);
    const nlohmann::json r = nlohmann::json::parse(in);
    const nlohmann::json& mesh = r.at("mesh");
    triangles = std::to_string(
        (mesh.contains("solid_facets") ? mesh.at("solid_facets") : mesh.at("facets")).get<long>());
    height =
        number(r.at("heights").at("max").get<double>() - r.at("heights").at("min").get<double>()) +
        " " + r.at("heights").at("units").get<std::string>();
  } catch (const std::exception&) {
    // The mesh was written; a report that cannot be read only leaves its columns empty.
  }
  return {job.input, "ok", triangles, height, number(job.seconds, 3), job.mesh};
}

void print_table(const std::vector<Job>& jobs) {
  std::vector<std::vector<std::string>> rows = {
      {"input", "status", "triangles", "height", "seconds", "output or error"}};
  for (const Job& job : jobs) rows.push_back(row_of(job));
  std::vector<std::size_t> width(rows[0].size(), 0);
  for (const auto& row : rows)
    for (std::size_t k = 0; k + 1 < row.size(); ++k) width[k] = std::max(width[k], row[k].size());
  for (const auto& row : rows) {
    std::string line;
    for (std::size_t k = 0; k < row.size(); ++k)
      line += k + 1 < row.size() ? row[k] + std::string(width[k] - row[k].size() + 2, ' ') : row[k];
    std::printf("%s\n", line.c_str());
  }
  std::fflush(stdout);
}

int run_batch(const BatchCommand& cmd) {
  std::vector<Job> jobs = plan(cmd);
  const bool quiet = is_quiet(*cmd.relief);
  std::vector<Running> running;
  std::size_t next = 0, done = 0;
  while (next < jobs.size() || !running.empty()) {
    while (running.size() < static_cast<std::size_t>(cmd.jobs) && next < jobs.size())
      running.push_back(start(cmd, jobs, next++));
    std::vector<pollfd> fds;
    for (const Running& r : running) fds.push_back({r.fd, POLLIN, 0});
    if (::poll(fds.data(), fds.size(), -1) < 0) {
      if (errno == EINTR) continue;
      throw br::IOError(std::string("cannot watch the jobs: ") + std::strerror(errno));
    }
    for (std::size_t k = fds.size(); k-- > 0;) {
      if (!(fds[k].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      Running& r = running[k];
      Job& job = jobs[r.job];
      char buffer[4096];
      const ssize_t n = ::read(r.fd, buffer, sizeof buffer);
      if (n > 0) {
        job.err.append(buffer, static_cast<std::size_t>(n));
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      ::close(r.fd);
      finish(r, job);
      ++done;
      // The input's own lines, then one line for it; a failure is shown even when quiet.
      if (!quiet || job.exit_code != 0) {
        std::fprintf(stderr, "[%zu/%zu] %s: %s (%.2f s)\n", done, jobs.size(), job.input.c_str(),
                     job.exit_code == 0 ? "ok" : ("failed: " + failure_of(job)).c_str(),
                     job.seconds);
        if (!quiet) {
          std::size_t start = 0;
          while (start < job.err.size()) {
            const std::size_t end = job.err.find('\n', start);
            std::fprintf(stderr, "  %s\n", job.err.substr(start, end - start).c_str());
            if (end == std::string::npos) break;
            start = end + 1;
          }
        }
      }
      running.erase(running.begin() + static_cast<std::ptrdiff_t>(k));
    }
  }
  print_table(jobs);
  std::size_t failed = 0;
  int code = 0;
  for (const Job& job : jobs)
    if (job.exit_code != 0) {
      ++failed;
      if (code == 0) code = job.exit_code;
    }
  if (!quiet || failed > 0)
    std::fprintf(stderr, "batch: %zu of %zu inputs made their relief%s\n", jobs.size() - failed,
                 jobs.size(), failed ? "; the others failed (see the table)" : "");
  return code;
}

}  // namespace

Command add_batch_command(CLI::App& app) {
  auto cmd = std::make_shared<BatchCommand>();
  CLI::App* batch = app.add_subcommand(
      "batch",
      "Build a relief for each of several inputs: DIR/NAME.stl (or --format) and DIR/NAME.json "
      "each, named after the input, then a table on stdout");
  batch
      ->add_option("INPUT", cmd->inputs,
                   "Normal images, depth images or 3D models (as relief takes them)")
      ->required();
  batch->add_option("--out-dir", cmd->out_dir, "Folder for the outputs (made if missing)")
      ->required();
  batch->add_option("--jobs", cmd->jobs, "Inputs run at once, each in its own process")
      ->capture_default_str();
  add_relief_options(batch, *cmd->relief);
  return {batch, [cmd, batch] {
            note_given_options(*batch, *cmd->relief);
            return run_batch(*cmd);
          }};
}

}  // namespace basrelief::cli
