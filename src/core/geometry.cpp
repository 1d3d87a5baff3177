#include "basrelief/geometry.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <unordered_map>

namespace basrelief {

std::vector<double> sample_heights_at_pixels(const ReliefMesh& mesh, int width, int height,
                                             double outside) {
  std::vector<double> out(static_cast<std::size_t>(width) * height, outside);
  std::vector<std::uint8_t> done(out.size(), 0);
  // Rasterise each triangle over the pixel centres inside its bounding box. A centre on an
  // edge shared by two triangles gets the same value from both, so the first one wins.
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    Eigen::Vector3d p[3];
    for (int k = 0; k < 3; ++k) p[k] = mesh.vertices.row(mesh.triangles(f, k)).transpose();
    const double det = (p[1].x() - p[0].x()) * (p[2].y() - p[0].y()) -
                       (p[2].x() - p[0].x()) * (p[1].y() - p[0].y());
    if (det == 0) continue;
    const double min_x = std::min({p[0].x(), p[1].x(), p[2].x()});
    const double max_x = std::max({p[0].x(), p[1].x(), p[2].x()});
    const double min_y = std::min({p[0].y(), p[1].y(), p[2].y()});
    const double max_y = std::max({p[0].y(), p[1].y(), p[2].y()});
    // Centre of column c is c + 0.5; of row r is height - r - 0.5.
    const int c0 = std::max(0, static_cast<int>(std::ceil(min_x - 0.5 - 1e-9)));
    const int c1 = std::min(width - 1, static_cast<int>(std::floor(max_x - 0.5 + 1e-9)));
    const int r0 = std::max(0, static_cast<int>(std::ceil(height - max_y - 0.5 - 1e-9)));
    const int r1 = std::min(height - 1, static_cast<int>(std::floor(height - min_y - 0.5 + 1e-9)));
    const double tol = -1e-9 * std::abs(det);
    for (int r = r0; r <= r1; ++r) {
      const double y = height - r - 0.5;
      for (int c = c0; c <= c1; ++c) {
        const std::size_t i = static_cast<std::size_t>(r) * width + c;
        if (done[i]) continue;
        const double x = c + 0.5;
        const double w1 =
            ((x - p[0].x()) * (p[2].y() - p[0].y()) - (p[2].x() - p[0].x()) * (y - p[0].y()));
        const double w2 =
            ((p[1].x() - p[0].x()) * (y - p[0].y()) - (x - p[0].x()) * (p[1].y() - p[0].y()));
        const double w0 = det - w1 - w2;
        const bool inside = det > 0 ? (w0 >= tol && w1 >= tol && w2 >= tol)
                                    : (w0 <= -tol && w1 <= -tol && w2 <= -tol);
        if (!inside) continue;
        out[i] = (w0 * p[0].z() + w1 * p[1].z() + w2 * p[2].z()) / det;
        done[i] = 1;
      }
    }
  }
  return out;
}

namespace {
std::uint64_t edge_key(int a, int b) {
  return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) |
         static_cast<std::uint32_t>(b);
}
}  // namespace

EdgeCensus count_edge_uses(const Triangles& triangles) {
  // Per undirected edge: uses in the direction (min -> max) and the other.
  std::unordered_map<std::uint64_t, std::pair<int, int>> uses;
  uses.reserve(static_cast<std::size_t>(triangles.rows()) * 2);
  for (Eigen::Index f = 0; f < triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = triangles(f, k), b = triangles(f, (k + 1) % 3);
      auto& u = uses[edge_key(std::min(a, b), std::max(a, b))];
      (a < b ? u.first : u.second) += 1;
    }
  EdgeCensus census;
  census.edges = uses.size();
  for (const auto& [key, u] : uses) {
    const int total = u.first + u.second;
    if (total == 1) ++census.boundary;
    if (total > 2) ++census.non_manifold;
    if (total == 2 && (u.first != 1 || u.second != 1)) ++census.inconsistent;
  }
  return census;
}

std::vector<std::vector<int>> boundary_loops(const Triangles& triangles) {
  // Directed edges without a twin are boundary edges; follow them head to tail.
  std::unordered_map<std::uint64_t, int> directed;
  directed.reserve(static_cast<std::size_t>(triangles.rows()) * 3);
  for (Eigen::Index f = 0; f < triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k) directed[edge_key(triangles(f, k), triangles(f, (k + 1) % 3))]++;
  std::unordered_multimap<int, int> next;  // from -> to
  for (const auto& [key, count] : directed) {
    const int a = static_cast<int>(key >> 32), b = static_cast<int>(key & 0xffffffffu);
    if (!directed.count(edge_key(b, a))) next.emplace(a, b);
  }
  std::vector<std::vector<int>> loops;
  while (!next.empty()) {
    auto it = next.begin();
    const int start = it->first;
    std::vector<int> loop{start};
    int at = it->second;
    next.erase(it);
    while (at != start) {
      loop.push_back(at);
      auto step = next.find(at);
      if (step == next.end()) break;  // open chain: a non-manifold boundary; keep what we have
      at = step->second;
      next.erase(step);
    }
    loops.push_back(std::move(loop));
  }
  std::sort(loops.begin(), loops.end(),
            [](const auto& a, const auto& b) { return a.front() < b.front(); });
  return loops;
}

double signed_volume(const ReliefMesh& mesh) {
  double v = 0;
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.triangles(f, 0));
    const Eigen::Vector3d b = mesh.vertices.row(mesh.triangles(f, 1));
    const Eigen::Vector3d c = mesh.vertices.row(mesh.triangles(f, 2));
    v += a.dot(b.cross(c));
  }
  return v / 6.0;
}

}  // namespace basrelief
