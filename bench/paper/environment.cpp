// Which machine, how loaded, which libraries and which commit made a report. The library keeps
// OpenCV, CGAL, Embree and OpenEXR private, so their versions are read here from the same headers
// the build compiled it against (one CMake configuration finds both).
#include <CGAL/version.h>
#include <OpenEXR/OpenEXRConfig.h>
#include <embree3/rtcore_config.h>
#include <sys/resource.h>
#include <sys/utsname.h>

#include <Eigen/Core>
#include <array>
#include <cstdio>
#include <fstream>
#include <opencv2/core/version.hpp>
#include <sstream>
#include <thread>

#include "paper.h"

#define PAPER_STRING2(x) #x
#define PAPER_STRING(x) PAPER_STRING2(x)

namespace paper {
namespace {

// The first line `command` prints, or "" if it fails.
std::string first_line_of(const std::string& command) {
  std::FILE* pipe = ::popen((command + " 2>/dev/null").c_str(), "r");
  if (!pipe) return {};
  std::array<char, 512> buffer{};
  std::string line;
  if (std::fgets(buffer.data(), buffer.size(), pipe)) line = buffer.data();
  if (::pclose(pipe) != 0) return {};
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
  return line;
}

std::string cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("model name", 0) == 0) {
      const auto colon = line.find(':');
      return colon == std::string::npos ? line : line.substr(colon + 2);
    }
  return "unknown";
}

double memory_gib() {
  std::ifstream in("/proc/meminfo");
  std::string key;
  double kib = 0;
  while (in >> key >> kib)
    if (key == "MemTotal:") return kib / (1024.0 * 1024.0);
  return 0;
}

}  // namespace

Json load_average() {
  std::ifstream in("/proc/loadavg");
  double one = 0, five = 0, fifteen = 0;
  if (!(in >> one >> five >> fifteen)) return nullptr;
  return Json::array({one, five, fifteen});
}

Json environment() {
  Json e;
  utsname os{};
  ::uname(&os);
  e["machine"] = {{"cpu", cpu_model()},
                  {"cores", std::thread::hardware_concurrency()},
                  {"memory_gib", memory_gib()},
                  {"os", std::string(os.sysname) + " " + os.release + " " + os.machine},
                  {"nice", ::getpriority(PRIO_PROCESS, 0)}};
  e["libraries"] = {{"basrelief", BASRELIEF_VERSION},
                    {"Eigen", PAPER_STRING(EIGEN_WORLD_VERSION) "." PAPER_STRING(
                                  EIGEN_MAJOR_VERSION) "." PAPER_STRING(EIGEN_MINOR_VERSION)},
                    {"CGAL", PAPER_STRING(CGAL_VERSION)},
                    {"OpenCV", CV_VERSION},
                    {"Embree", RTC_VERSION_STRING},
                    {"OpenEXR", OPENEXR_VERSION_STRING},
                    {"compiler", __VERSION__}};
  const std::string git = "git -C '" + std::string(BASRELIEF_SOURCE_DIR) + "' ";
  const std::string commit = first_line_of(git + "rev-parse HEAD");
  e["git"] = {{"commit", commit.empty() ? "unknown (not a git checkout)" : commit},
              {"describe", first_line_of(git + "describe --always --dirty")},
              {"uncommitted_changes",
               !first_line_of(git + "status --porcelain --untracked-files=no").empty()}};
  return e;
}

}  // namespace paper
