// The paper's vertex-to-surface distance (Sec. 5, Eq. 8) with CGAL's AABB tree.
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/Simple_cartesian.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <utility>

#include "basrelief/metrics.h"

namespace basrelief {

namespace {

using Kernel = CGAL::Simple_cartesian<double>;

// A triangle of a ReliefMesh by index: 16 bytes a primitive instead of a stored Triangle_3 (72),
// which matters for the 2-million-facet full-resolution reliefs the levels are compared with.
struct FacePrimitive {
  using Id = int;
  using Point = Kernel::Point_3;
  using Datum = Kernel::Triangle_3;
  using Handle = std::pair<const ReliefMesh*, int>;

  FacePrimitive() = default;
  explicit FacePrimitive(std::vector<Handle>::const_iterator it)
      : mesh_(it->first), face_(it->second) {}

  [[nodiscard]] Id id() const { return face_; }
  [[nodiscard]] Datum datum() const { return {corner(0), corner(1), corner(2)}; }
  [[nodiscard]] Point reference_point() const { return corner(0); }

 private:
  [[nodiscard]] Point corner(int k) const {
    const auto v = mesh_->vertices.row(mesh_->triangles(face_, k));
    return {v(0), v(1), v(2)};
  }
  const ReliefMesh* mesh_ = nullptr;
  int face_ = 0;
};

using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, FacePrimitive>>;

void require_finite(const ReliefMesh& mesh, const char* which) {
  if (!mesh.vertices.allFinite())
    throw InvalidInputError(std::string("the ") + which +
                            " mesh has a coordinate that is not finite");
}

}  // namespace

double bounding_box_diagonal(const ReliefMesh& mesh) {
  if (mesh.vertices.rows() == 0) return 0;
  return (mesh.vertices.colwise().maxCoeff() - mesh.vertices.colwise().minCoeff()).norm();
}

struct SurfaceDistanceReference::Impl {
  ReliefMesh to;
  std::vector<FacePrimitive::Handle> faces;
  Tree tree;
  double diagonal = 0;
};

SurfaceDistanceReference::SurfaceDistanceReference(const ReliefMesh& to)
    : impl_(std::make_unique<Impl>()) {
  require_finite(to, "reference");
  impl_->to = to;
  const ReliefMesh& mesh = impl_->to;  // the primitives point into the kept copy
  const Eigen::Index nv = mesh.vertices.rows();
  std::vector<FacePrimitive::Handle>& faces = impl_->faces;
  faces.reserve(static_cast<std::size_t>(mesh.triangles.rows()));
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    bool valid = true;
    for (int k = 0; k < 3; ++k)
      valid = valid && mesh.triangles(f, k) >= 0 && mesh.triangles(f, k) < nv;
    if (!valid)
      throw InvalidInputError("the reference mesh has a triangle with a bad vertex index");
    const Eigen::Vector3d a = mesh.vertices.row(mesh.triangles(f, 0));
    const Eigen::Vector3d b = mesh.vertices.row(mesh.triangles(f, 1));
    const Eigen::Vector3d c = mesh.vertices.row(mesh.triangles(f, 2));
    if ((b - a).cross(c - a).squaredNorm() > 0) faces.emplace_back(&mesh, static_cast<int>(f));
  }
  if (faces.empty()) throw InvalidInputError("the reference mesh has no triangle of non-zero area");
  impl_->tree.insert(faces.cbegin(), faces.cend());
  // Built here, not lazily inside the first query, so that the parallel queries only read.
  impl_->tree.build();
  impl_->tree.accelerate_distance_queries();
  impl_->diagonal = bounding_box_diagonal(mesh);
}

SurfaceDistanceReference::~SurfaceDistanceReference() = default;
SurfaceDistanceReference::SurfaceDistanceReference(SurfaceDistanceReference&&) noexcept = default;
SurfaceDistanceReference& SurfaceDistanceReference::operator=(SurfaceDistanceReference&&) noexcept =
    default;

SurfaceDistance SurfaceDistanceReference::distance_from(const ReliefMesh& from) const {
  if (from.vertices.rows() == 0) throw InvalidInputError("the mesh to measure has no vertices");
  require_finite(from, "measured");
  const Tree& tree = impl_->tree;
  SurfaceDistance d;
  d.reference_triangles = impl_->faces.size();
  d.diagonal = impl_->diagonal;
  const auto n = static_cast<std::ptrdiff_t>(from.vertices.rows());
  d.per_vertex.resize(static_cast<std::size_t>(n));
#pragma omp parallel for schedule(dynamic, 4096)
  for (std::ptrdiff_t v = 0; v < n; ++v) {
    const Kernel::Point_3 p(from.vertices(v, 0), from.vertices(v, 1), from.vertices(v, 2));
    d.per_vertex[static_cast<std::size_t>(v)] = std::sqrt(tree.squared_distance(p));
  }
  double sum = 0, sum2 = 0;
  for (double x : d.per_vertex) {
    d.max = std::max(d.max, x);
    sum += x;
    sum2 += x * x;
  }
  d.mean = sum / static_cast<double>(n);
  d.rms = std::sqrt(sum2 / static_cast<double>(n));
  if (d.diagonal > 0) {
    d.max_relative = d.max / d.diagonal;
    d.mean_relative = d.mean / d.diagonal;
    d.rms_relative = d.rms / d.diagonal;
  }
  return d;
}

SurfaceDistance surface_distance(const ReliefMesh& from, const ReliefMesh& to) {
  // The measured mesh is checked first, as before the reference existed as an object.
  if (from.vertices.rows() == 0) throw InvalidInputError("the mesh to measure has no vertices");
  require_finite(from, "measured");
  return SurfaceDistanceReference(to).distance_from(from);
}

SymmetricSurfaceDistance symmetric_surface_distance(const ReliefMesh& mesh,
                                                    const ReliefMesh& reference) {
  SymmetricSurfaceDistance s;
  s.forward = surface_distance(mesh, reference);
  s.backward = surface_distance(reference, mesh);
  s.max = std::max(s.forward.max, s.backward.max);
  const double diagonal = s.forward.diagonal;
  s.max_relative = diagonal > 0 ? s.max / diagonal : 0;
  return s;
}

}  // namespace basrelief
