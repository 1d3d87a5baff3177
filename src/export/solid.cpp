// Closing a relief into a printable solid. The bottom is the outline triangulated with CGAL's
// constrained Delaunay triangulation, so it needs no more triangles than the outline has vertices
// (a copy of the whole top surface would double the file).
#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include <deque>
#include <unordered_map>
#include <unordered_set>

#include "basrelief/export.h"

namespace basrelief {

namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
struct FaceInfo {
  int nesting = -1;
};
using VertexBase = CGAL::Triangulation_vertex_base_with_info_2<int, Kernel>;
using FaceBaseInfo = CGAL::Triangulation_face_base_with_info_2<FaceInfo, Kernel>;
using FaceBase = CGAL::Constrained_triangulation_face_base_2<Kernel, FaceBaseInfo>;
using Tds = CGAL::Triangulation_data_structure_2<VertexBase, FaceBase>;
using Cdt = CGAL::Constrained_Delaunay_triangulation_2<Kernel, Tds, CGAL::Exact_predicates_tag>;

// Nesting depth of every face: 0 outside, 1 inside the outer outline, 2 in a hole, ...
// (the flood fill of CGAL's "polygon with holes" example).
void mark_nesting(Cdt& cdt) {
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) f->info().nesting = -1;
  std::deque<std::pair<Cdt::Face_handle, int>> seeds{{cdt.infinite_face(), 0}};
  while (!seeds.empty()) {
    auto [seed, level] = seeds.front();
    seeds.pop_front();
    if (seed->info().nesting != -1) continue;
    std::deque<Cdt::Face_handle> queue{seed};
    while (!queue.empty()) {
      Cdt::Face_handle f = queue.front();
      queue.pop_front();
      if (f->info().nesting != -1) continue;
      f->info().nesting = level;
      for (int i = 0; i < 3; ++i) {
        Cdt::Face_handle n = f->neighbor(i);
        if (n->info().nesting != -1) continue;
        if (cdt.is_constrained(Cdt::Edge(f, i)))
          seeds.emplace_back(n, level + 1);
        else
          queue.push_back(n);
      }
    }
  }
}

}  // namespace

ReliefMesh make_solid(const ReliefMesh& relief, double base) {
  if (!(base > 0)) throw InvalidInputError("the base thickness must be > 0");
  const Eigen::Index nv = relief.vertices.rows();
  const Triangles& top = relief.triangles;
  if (top.rows() == 0) throw InvalidInputError("cannot make a solid of an empty mesh");
  for (Eigen::Index f = 0; f < top.rows(); ++f) {
    const Eigen::Vector2d a = relief.vertices.row(top(f, 0)).head<2>();
    const Eigen::Vector2d b = relief.vertices.row(top(f, 1)).head<2>();
    const Eigen::Vector2d c = relief.vertices.row(top(f, 2)).head<2>();
    const Eigen::Vector2d e1 = b - a, e2 = c - a;
    if (!(e1.x() * e2.y() - e1.y() * e2.x() > 0))
      throw InvalidInputError("make_solid needs a height field (every triangle counter-clockwise)");
  }

  // Boundary edges: directed edges whose twin is missing. The top lies to their left.
  std::unordered_set<std::uint64_t> directed;
  auto key = [](int a, int b) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) |
           static_cast<std::uint32_t>(b);
  };
  directed.reserve(static_cast<std::size_t>(top.rows()) * 3);
  for (Eigen::Index f = 0; f < top.rows(); ++f)
    for (int k = 0; k < 3; ++k) directed.insert(key(top(f, k), top(f, (k + 1) % 3)));
  std::vector<std::pair<int, int>> boundary;
  for (Eigen::Index f = 0; f < top.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = top(f, k), b = top(f, (k + 1) % 3);
      if (!directed.count(key(b, a))) boundary.emplace_back(a, b);
    }
  if (boundary.empty()) throw InvalidInputError("the relief has no boundary to close");

  // Bottom vertices: one per boundary vertex, in order of first appearance (deterministic).
  std::unordered_map<int, int> bottom_of;
  std::vector<int> bottom_sources;
  for (const auto& [a, b] : boundary)
    for (int v : {a, b})
      if (bottom_of.emplace(v, static_cast<int>(nv + bottom_sources.size())).second)
        bottom_sources.push_back(v);
  const double bottom_z = relief.vertices.col(2).minCoeff() - base;

  Cdt cdt;
  std::unordered_map<int, Cdt::Vertex_handle> handle;
  for (int v : bottom_sources) {
    const std::size_t before = cdt.number_of_vertices();
    Cdt::Vertex_handle h =
        cdt.insert(Kernel::Point_2(relief.vertices(v, 0), relief.vertices(v, 1)));
    if (cdt.number_of_vertices() == before)
      throw InvalidInputError("make_solid: two boundary vertices share a position");
    h->info() = bottom_of[v];
    handle[v] = h;
  }
  for (const auto& [a, b] : boundary) cdt.insert_constraint(handle[a], handle[b]);
  if (cdt.number_of_vertices() != bottom_sources.size())
    throw InvalidInputError("make_solid: the outline crosses itself");
  mark_nesting(cdt);

  std::vector<std::array<int, 3>> faces;
  faces.reserve(static_cast<std::size_t>(top.rows()) + 3 * boundary.size());
  for (Eigen::Index f = 0; f < top.rows(); ++f) faces.push_back({top(f, 0), top(f, 1), top(f, 2)});
  for (const auto& [a, b] : boundary) {
    // Wall quad below the edge a -> b, facing away from the top (to the right of a -> b).
    const int a_low = bottom_of[a], b_low = bottom_of[b];
    faces.push_back({a, a_low, b});
    faces.push_back({b, a_low, b_low});
  }
  for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
    if (f->info().nesting % 2 != 1) continue;
    // CGAL's faces are counter-clockwise from above; the bottom faces down.
    faces.push_back({f->vertex(0)->info(), f->vertex(2)->info(), f->vertex(1)->info()});
  }

  ReliefMesh solid;
  solid.vertices.resize(nv + static_cast<Eigen::Index>(bottom_sources.size()), 3);
  solid.vertices.topRows(nv) = relief.vertices;
  for (std::size_t i = 0; i < bottom_sources.size(); ++i) {
    const Eigen::Index row = nv + static_cast<Eigen::Index>(i);
    solid.vertices.row(row) = relief.vertices.row(bottom_sources[i]);
    solid.vertices(row, 2) = bottom_z;
  }
  solid.triangles.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (std::size_t f = 0; f < faces.size(); ++f)
    for (int k = 0; k < 3; ++k) solid.triangles(static_cast<Eigen::Index>(f), k) = faces[f][k];
  return solid;
}

}  // namespace basrelief
