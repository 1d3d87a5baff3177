#pragma once
// Shared by the fuzz harnesses: a scratch file per process on a memory file system (the readers
// under test take paths), the mask that may lead an input, and the check of a relief's mesh.
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "basrelief/types.h"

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

// A mask's file leading the input: two bytes give its length, and it follows. Moves it into
// `mask` and `data` past it; false when the input is too short to hold the length.
inline bool take_mask(const std::uint8_t*& data, std::size_t& size,
                      std::vector<std::uint8_t>& mask) {
  if (size < 2) return false;
  const std::size_t mask_size = std::min<std::size_t>(data[0] | (data[1] << 8), size - 2);
  mask.assign(data + 2, data + 2 + mask_size);
  data += 2 + mask_size;
  size -= 2 + mask_size;
  return true;
}

// Aborts unless the mesh has triangles, finite vertices and valid indices, and, when `closed`,
// every directed edge once and its reverse once (a closed, consistently oriented solid).
inline void check_mesh(const ReliefMesh& m, bool closed) {
  const auto nv = m.vertices.rows();
  if (m.triangles.rows() == 0 || !m.vertices.allFinite() || m.triangles.minCoeff() < 0 ||
      m.triangles.maxCoeff() >= nv)
    std::abort();
  if (!closed) return;
  std::map<std::pair<int, int>, int> uses;
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k) ++uses[{m.triangles(f, k), m.triangles(f, (k + 1) % 3)}];
  for (const auto& [edge, n] : uses)
    if (n != 1 || !uses.count({edge.second, edge.first})) std::abort();
}

}  // namespace basrelief::fuzz
