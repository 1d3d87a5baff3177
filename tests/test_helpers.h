#pragma once
// Shared helpers for the tests: temporary folders and small measurements.
#include <sys/wait.h>
#include <unistd.h>
#include <zlib.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "basrelief/types.h"

namespace basrelief::testing {

/// The shell command that runs the CLI at `cli`: behind $BASRELIEF_TEST_CLI_WRAPPER when that is
/// set (`make valgrind` puts valgrind there), so the end-to-end tests double as memory checks.
inline std::string cli_command(const std::string& cli) {
  const char* wrapper = std::getenv("BASRELIEF_TEST_CLI_WRAPPER");
  return (wrapper && *wrapper) ? std::string(wrapper) + " " + cli : cli;
}

/// A fresh folder under the system temp dir, removed with the object.
class TempDir {
 public:
  TempDir() {
    static int counter = 0;
    path_ = std::filesystem::temp_directory_path() /
            ("basrelief-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  [[nodiscard]] std::string file(const std::string& name) const { return (path_ / name).string(); }
  [[nodiscard]] const std::filesystem::path& path() const { return path_; }
  /// Number of entries in the folder (to check that nothing was left behind).
  [[nodiscard]] std::size_t entries() const {
    return static_cast<std::size_t>(std::distance(std::filesystem::directory_iterator(path_),
                                                  std::filesystem::directory_iterator()));
  }

 private:
  std::filesystem::path path_;
};

/// What a run of the CLI gave: its exit code and what it wrote to stdout and stderr.
struct CliRun {
  int exit_code = -1;
  std::string out, err;
};

/// Runs `cli args` (behind cli_command's wrapper) with stdout and stderr captured to files in
/// `logs`, so that neither is a terminal, as when piped.
inline CliRun run_cli(const std::string& cli, const std::string& args, const TempDir& logs) {
  const std::string out = logs.file("stdout.bin"), err = logs.file("stderr.txt");
  const std::string command = cli_command(cli) + " " + args + " > " + out + " 2> " + err;
  const int status = std::system(command.c_str());
  CliRun r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  auto read = [](const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  };
  r.out = read(out);
  r.err = read(err);
  std::filesystem::remove(out);
  std::filesystem::remove(err);
  return r;
}

/// RMS of (a - b) over the entries where mask is nonzero (all when mask is empty).
inline double rms_difference(const std::vector<double>& a, const std::vector<double>& b,
                             const std::vector<std::uint8_t>& mask = {}) {
  double sum = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!mask.empty() && !mask[i]) continue;
    sum += (a[i] - b[i]) * (a[i] - b[i]);
    ++n;
  }
  return n ? std::sqrt(sum / static_cast<double>(n)) : 0.0;
}

inline double range_of(const std::vector<double>& v) {
  double lo = v[0], hi = v[0];
  for (double x : v) {
    lo = std::min(lo, x);
    hi = std::max(hi, x);
  }
  return hi - lo;
}

// A minimal valid PNG of 8-bit grey + alpha (colour type 4), which OpenCV cannot write.
inline void write_grey_alpha_png(const std::string& path, int w, int h) {
  auto be32 = [](std::string& s, std::uint32_t v) {
    for (int k = 3; k >= 0; --k) s.push_back(static_cast<char>((v >> (8 * k)) & 0xff));
  };
  auto chunk = [&](std::string& out, const char* type, const std::string& data) {
    be32(out, static_cast<std::uint32_t>(data.size()));
    std::string body = std::string(type, 4) + data;
    out += body;
    be32(out, static_cast<std::uint32_t>(crc32(0, reinterpret_cast<const Bytef*>(body.data()),
                                               static_cast<uInt>(body.size()))));
  };
  std::string ihdr;
  be32(ihdr, static_cast<std::uint32_t>(w));
  be32(ihdr, static_cast<std::uint32_t>(h));
  ihdr += std::string("\x08\x04\x00\x00\x00", 5);
  std::string raw;
  for (int r = 0; r < h; ++r) {
    raw.push_back(0);  // filter: none
    for (int c = 0; c < w; ++c) raw += std::string("\x80\xff", 2);
  }
  std::vector<Bytef> packed(compressBound(static_cast<uLong>(raw.size())));
  uLongf packed_size = static_cast<uLongf>(packed.size());
  compress(packed.data(), &packed_size, reinterpret_cast<const Bytef*>(raw.data()),
           static_cast<uLong>(raw.size()));
  std::string png("\x89PNG\r\n\x1a\n", 8);
  chunk(png, "IHDR", ihdr);
  chunk(png, "IDAT", std::string(reinterpret_cast<const char*>(packed.data()), packed_size));
  chunk(png, "IEND", "");
  std::ofstream(path, std::ios::binary) << png;
}

}  // namespace basrelief::testing
