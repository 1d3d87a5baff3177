#pragma once
// Shared by the fuzz harnesses: a scratch file per process on a memory file system (the readers
// under test take paths).
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

namespace basrelief::fuzz {

inline std::string scratch_path(const std::string& extension) {
  static const std::filesystem::path dir = [] {
    std::error_code ec;
    const std::filesystem::path shm = "/dev/shm";
    return std::filesystem::is_directory(shm, ec) ? shm : std::filesystem::temp_directory_path();
  }();
  return (dir / ("basrelief-fuzz-" + std::to_string(::getpid()) + extension)).string();
}

inline void write_file(const std::string& path, const std::uint8_t* data, std::size_t size) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
}

// Removes the file when the harness returns (or throws).
struct Scratch {
  std::string path;
  explicit Scratch(const std::string& extension) : path(scratch_path(extension)) {}
  ~Scratch() {
    std::error_code ec;
    std::filesystem::remove(path, ec);
  }
};

}  // namespace basrelief::fuzz
