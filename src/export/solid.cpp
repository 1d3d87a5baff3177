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

// Boundary edges: directed edges whose twin is missing. The top lies to their left.
std::vector<std::pair<int, int>> boundary_edges(const Triangles& top) {
  auto key = [](int a, int b) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) |
           static_cast<std::uint32_t>(b);
  };
  std::unordered_set<std::uint64_t> directed;
  directed.reserve(static_cast<std::size_t>(top.rows()) * 3);
  for (Eigen::Index f = 0; f < top.rows(); ++f)
    for (int k = 0; k < 3; ++k) directed.insert(key(top(f, k), top(f, (k + 1) % 3)));
  std::vector<std::pair<int, int>> boundary;
  for (Eigen::Index f = 0; f < top.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = top(f, k), b = top(f, (k + 1) % 3);
      if (!directed.count(key(b, a))) boundary.emplace_back(a, b);
    }
  return boundary;
}

// A cut-out whose outline touches itself at a vertex (two regions meeting at a corner) has a
// vertex that is not manifold: its walls would share one vertical edge four times. Splitting such
// a vertex into one copy per fan of faces around it, and closing with a mirrored copy of the top
// as the bottom (the outline's triangulation cannot hold two vertices at one position), gives a
// manifold solid again.
ReliefMesh solid_with_split_pinches(ReliefMesh top, double base,
                                    const std::vector<std::pair<int, int>>& boundary) {
  const Eigen::Index nv = top.vertices.rows();
  std::vector<int> outgoing(static_cast<std::size_t>(nv), 0);
  for (const auto& e : boundary) ++outgoing[static_cast<std::size_t>(e.first)];
  std::vector<std::vector<Eigen::Index>> faces_of(static_cast<std::size_t>(nv));
  for (Eigen::Index f = 0; f < top.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      faces_of[static_cast<std::size_t>(top.triangles(f, k))].push_back(f);
  std::vector<Eigen::RowVector3d> extra;
  for (Eigen::Index v = 0; v < nv; ++v) {
    if (outgoing[static_cast<std::size_t>(v)] < 2) continue;
    const auto& faces = faces_of[static_cast<std::size_t>(v)];
    // Union faces around v that share an edge (v, w).
    std::vector<std::size_t> parent(faces.size());
    for (std::size_t i = 0; i < faces.size(); ++i) parent[i] = i;
    auto find = [&](std::size_t i) {
      while (parent[i] != i) i = parent[i] = parent[parent[i]];
      return i;
    };
    std::unordered_map<int, std::size_t> first_with;
    for (std::size_t i = 0; i < faces.size(); ++i)
      for (int k = 0; k < 3; ++k) {
        const int w = top.triangles(faces[i], k);
        if (w == v) continue;
        auto [it, fresh] = first_with.emplace(w, i);
        if (!fresh) parent[find(i)] = find(it->second);
      }
    std::unordered_map<std::size_t, int> copy_of_fan;
    for (std::size_t i = 0; i < faces.size(); ++i) {
      const std::size_t fan = find(i);
      if (fan == find(0)) continue;  // the first fan keeps the vertex
      auto [it, fresh] =
          copy_of_fan.emplace(fan, static_cast<int>(nv + static_cast<Eigen::Index>(extra.size())));
      if (fresh) extra.push_back(top.vertices.row(v));
      for (int k = 0; k < 3; ++k)
        if (top.triangles(faces[i], k) == v) top.triangles(faces[i], k) = it->second;
    }
  }
  top.vertices.conservativeResize(nv + static_cast<Eigen::Index>(extra.size()), 3);
  for (std::size_t i = 0; i < extra.size(); ++i)
    top.vertices.row(nv + static_cast<Eigen::Index>(i)) = extra[i];

  const Eigen::Index n = top.vertices.rows(), nf = top.triangles.rows();
  const std::vector<std::pair<int, int>> edges = boundary_edges(top.triangles);
  ReliefMesh solid;
  solid.vertices.resize(2 * n, 3);
  solid.vertices.topRows(n) = top.vertices;
  solid.vertices.bottomRows(n) = top.vertices;
  solid.vertices.bottomRows(n).col(2).setConstant(top.vertices.col(2).minCoeff() - base);
  solid.triangles.resize(2 * nf + 2 * static_cast<Eigen::Index>(edges.size()), 3);
  for (Eigen::Index f = 0; f < nf; ++f) {
    solid.triangles.row(f) = top.triangles.row(f);
    solid.triangles.row(nf + f) << top.triangles(f, 0) + n, top.triangles(f, 2) + n,
        top.triangles(f, 1) + n;
  }
  Eigen::Index row = 2 * nf;
  for (const auto& [a, b] : edges) {
    solid.triangles.row(row++) << a, a + static_cast<int>(n), b;
    solid.triangles.row(row++) << b, a + static_cast<int>(n), b + static_cast<int>(n);
  }
  return solid;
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

  const std::vector<std::pair<int, int>> boundary = boundary_edges(top);
  if (boundary.empty()) throw InvalidInputError("the relief has no boundary to close");
  {
    std::unordered_map<int, int> outgoing;
    for (const auto& e : boundary)
      if (++outgoing[e.first] > 1) return solid_with_split_pinches(relief, base, boundary);
  }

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
