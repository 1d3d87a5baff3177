// The outputs of a run as one transaction (issue 9): collisions refused, nothing left after a
// failure or an interrupt, stale staging files of killed runs cleaned, all or none written.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <sstream>
#include <thread>

#include "basrelief/io.h"
#include "basrelief/render.h"
#include "output_files.h"
#include "test_helpers.h"

using basrelief::testing::TempDir;
namespace cli = basrelief::cli;
namespace fs = std::filesystem;

namespace {

struct CliResult {
  int exit_code = -1;
  std::string err;
};

// `prefix` runs before the command in the same shell (e.g. a ulimit).
CliResult run(const std::string& args, const TempDir& logs, const std::string& prefix = "") {
  const std::string err_path = logs.file("stderr.txt");
  const std::string command = prefix + basrelief::testing::cli_command(BASRELIEF_CLI) + " " + args +
                              " 2> " + err_path + " > /dev/null";
  const int status = std::system(("bash -c '" + command + "'").c_str());
  CliResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(err_path);
  std::stringstream ss;
  ss << in.rdbuf();
  r.err = ss.str();
  fs::remove(err_path);
  return r;
}

std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::vector<std::string> names_in(const TempDir& dir) {
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir.path()))
    names.push_back(entry.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

std::size_t count_lines(const std::string& s) {
  return static_cast<std::size_t>(std::count(s.begin(), s.end(), '\n'));
}

// A process id that is certainly not running: a child that has exited and been reaped.
long dead_pid() {
  const pid_t child = fork();
  if (child == 0) _exit(0);
  waitpid(child, nullptr, 0);
  return child;
}

const std::string example = BASRELIEF_EXAMPLE;

}  // namespace

TEST(CliOutputs, OutputsSharingAPathAreRefusedBeforeAnyWork) {
  TempDir out, logs;
  const std::string m = out.file("m.stl");
  for (const std::string& args :
       {"relief " + example + " -o " + m + " --report " + m,
        "relief " + example + " -o " + m + " --heightmap " + out.file("h.png") + " --preview " +
            out.file("./h.png"),
        "relief " + example + " -o " + out.file("x/../m.stl") + " --report " + m + " --mesh full",
        "relief " + example + " -o " + m + " --heightmap " + out.file("d.png") +
            " --save-density " + out.file("d.png")}) {
    fs::create_directories(out.path() / "x");
    const CliResult r = run(args, logs);
    EXPECT_EQ(r.exit_code, 2) << args;
    EXPECT_EQ(count_lines(r.err), 1u) << r.err;
    EXPECT_NE(r.err.find("own path"), std::string::npos) << r.err;
    fs::remove_all(out.path() / "x");
    EXPECT_TRUE(names_in(out).empty()) << args;
  }
}

TEST(CliOutputs, AnOutputOnAnInputIsRefusedAndTheInputKept) {
  TempDir out, logs;
  const std::string input = out.file("in.png"), mask = out.file("mask.png");
  fs::copy_file(example, input);
  // A mask that covers everything: any PNG whose pixels are nonzero will do.
  fs::copy_file(example, mask);
  const std::string mask_before = read_bytes(mask);
  for (const std::string& args :
       {"relief " + input + " -o " + out.file("m.stl") + " --mask " + mask + " --heightmap " + mask,
        "relief " + input + " -o " + out.file("m.stl") + " --report " +
            out.file("sub/../in.png")}) {
    fs::create_directories(out.path() / "sub");
    const CliResult r = run(args, logs);
    fs::remove_all(out.path() / "sub");
    EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.err;
    EXPECT_EQ(count_lines(r.err), 1u) << r.err;
  }
  EXPECT_EQ(read_bytes(mask), mask_before);
  EXPECT_EQ(read_bytes(input), read_bytes(example));
  EXPECT_EQ(names_in(out), (std::vector<std::string>{"in.png", "mask.png"}));
}

TEST(CliOutputs, RenderDepthOnTheNormalImagePathIsRefused) {
  TempDir out, logs;
  const std::string model = std::string(BASRELIEF_DATA_DIR) + "/models/armadillo.obj";
  if (!fs::exists(model)) GTEST_SKIP() << "no shared data";
  const CliResult r = run(
      "render " + model + " --size 64 -o " + out.file("n.png") + " --depth " + out.file("n.png"),
      logs);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_TRUE(names_in(out).empty());
}

TEST(CliOutputs, AFailedWriteLeavesNoOutputAtAll) {
  // A file size limit of 1 MB (SIGXFSZ ignored, so writes fail with EFBIG): the heightmap fits,
  // the full-resolution mesh does not. Before, the heightmap stayed behind after exit 2.
  TempDir out, logs;
  const CliResult r =
      run("relief " + example + " -o " + out.file("m.stl") + " --mesh full --heightmap " +
              out.file("h.png") + " --report " + out.file("r.json") + " -q",
          logs, "trap \"\" XFSZ; ulimit -f 2048; ");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_EQ(count_lines(r.err), 1u) << r.err;
  EXPECT_NE(r.err.find("File too large"), std::string::npos) << r.err;
  EXPECT_TRUE(names_in(out).empty()) << names_in(out).size() << " files left";
}

TEST(CliOutputs, AnInterruptedRunLeavesNoPartialFile) {
  // SIGINT or SIGTERM the moment a staging file appears (the run is writing its outputs): the
  // folder must then hold nothing. Killed before its handler existed, the run left the staging
  // files (and the library's temporary files) of a 100 MB mesh behind.
  TempDir in, out;
  const std::string input = in.file("big.png");
  basrelief::save_normal_image(
      input, basrelief::render_analytic_normals(basrelief::medallion_scene(), 1024, 1024), 8);
  const std::string cli = BASRELIEF_CLI, mesh = out.file("m.obj"), heightmap = out.file("h.png");
  for (int signal : {SIGINT, SIGTERM}) {
    const pid_t child = fork();
    if (child == 0) {
      // The CLI replaces this process, so the signal reaches it directly. OBJ is text: a long
      // write, so the signal surely arrives during it.
      execl(cli.c_str(), cli.c_str(), "relief", input.c_str(), "-o", mesh.c_str(), "--mesh", "full",
            "--heightmap", heightmap.c_str(), "-q", static_cast<char*>(nullptr));
      _exit(127);
    }
    bool interrupted = false;
    int status = 0;
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (waitpid(child, &status, WNOHANG) == 0) {
      if (!interrupted) {
        for (const std::string& name : names_in(out))
          if (name.find(".part") != std::string::npos) {
            kill(child, signal);
            interrupted = true;
          }
      }
      if (std::chrono::steady_clock::now() > give_up) kill(child, SIGKILL);
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    EXPECT_TRUE(interrupted) << "the run ended before it wrote anything";
    EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == signal) << status;
    EXPECT_TRUE(names_in(out).empty()) << names_in(out).size() << " files left, e.g. "
                                       << (names_in(out).empty() ? "" : names_in(out)[0]);
    for (const std::string& name : names_in(out)) fs::remove(out.path() / name);
  }
}

TEST(CliOutputs, StaleStagingFilesOfDeadRunsAreRemoved) {
  TempDir out, logs;
  const long dead = dead_pid();
  const std::string stale_part = ".m.stl.basrelief-" + std::to_string(dead) + ".part";
  const std::string stale_tmp = ".m.stl.tmp" + std::to_string(dead) + "-3";
  const std::string live_part = ".other.stl.basrelief-" + std::to_string(getpid()) + ".part";
  const std::string unrelated = ".m.stl.partial";
  // Near misses stay; the last one's number does not fit a long, and used to end the run with
  // "internal error: stol" before anything was written.
  const std::string d = std::to_string(dead);
  const std::vector<std::string> near_misses = {".basrelief-" + d + ".part",
                                                "m.stl.basrelief-" + d + ".part",
                                                ".m.stl.basrelief-.part",
                                                ".m.stl.tmp" + d + "-",
                                                ".m.stl.tmp-3",
                                                ".m.stl.tmpx" + d + "-3",
                                                ".m.stl.basrelief-" + d + "x.part",
                                                ".m.stl.basrelief-99999999999999999999999.part"};
  for (const std::string& name : {stale_part, stale_tmp, live_part, unrelated})
    std::ofstream(out.file(name)) << "left behind";
  for (const std::string& name : near_misses) std::ofstream(out.file(name)) << "not ours";
  const CliResult r = run("relief " + example + " -o " + out.file("m.stl") + " -q", logs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::vector<std::string> expected = near_misses;
  expected.insert(expected.end(), {unrelated, live_part, "m.stl"});
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(names_in(out), expected);
}

TEST(CliOutputs, TransactionCommitsAllOrRemovesAll) {
  TempDir dir;
  const std::string a = dir.file("a.txt"), b = dir.file("b.txt");
  std::ofstream(a) << "old a";
  {
    cli::OutputFiles files({});
    files.declare(a, "first");
    files.declare(b, "second");
    files.write(a, [](std::ostream& out) { out << "new a"; });
    // b fails: leaving the scope without commit removes a's staging file.
  }
  EXPECT_EQ(read_bytes(a), "old a");
  EXPECT_FALSE(fs::exists(b));
  EXPECT_EQ(names_in(dir), (std::vector<std::string>{"a.txt"}));
  {
    cli::OutputFiles files({});
    files.declare(a, "first");
    files.declare(b, "second");
    EXPECT_EQ(files.write(a, [](std::ostream& out) { out << "new a"; }), 5u);
    files.write(b, [](std::ostream& out) { out << "new b"; });
    EXPECT_EQ(read_bytes(a), "old a");  // nothing is in place before the commit
    files.commit();
  }
  EXPECT_EQ(read_bytes(a), "new a");
  EXPECT_EQ(read_bytes(b), "new b");
  EXPECT_EQ(names_in(dir), (std::vector<std::string>{"a.txt", "b.txt"}));
  cli::OutputFiles files({a});
  EXPECT_THROW(files.declare(dir.file("./a.txt"), "output"), basrelief::InvalidInputError);
  files.declare(b, "one");
  EXPECT_THROW(files.declare(b, "two"), basrelief::InvalidInputError);
}
