// Error-driven meshing of a height field: greedy insertion of the worst pixel (Garland &
// Heckbert 1995). Every face created by a Delaunay insertion is incident to the new vertex, so
// after each insertion only that star is rescanned; faces carry a fresh id when (re)created and
// queue entries with an old id are skipped.
#include <CGAL/Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include <chrono>
#include <cmath>
#include <queue>

#include "basrelief/sampling.h"

namespace basrelief {

namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
struct FaceInfo {
  std::uint64_t id = 0;
};
using VertexBase = CGAL::Triangulation_vertex_base_with_info_2<int, Kernel>;  // insertion order
using FaceBase = CGAL::Triangulation_face_base_with_info_2<FaceInfo, Kernel>;
using Tds = CGAL::Triangulation_data_structure_2<VertexBase, FaceBase>;
using Delaunay = CGAL::Delaunay_triangulation_2<Kernel, Tds>;

struct Candidate {
  double error;
  std::uint64_t id;
  int pixel;
  Delaunay::Face_handle face;
  bool operator<(const Candidate& o) const {
    return error < o.error || (error == o.error && id > o.id);  // deterministic ties
  }
};

}  // namespace

ReliefMesh error_driven_mesh(const std::vector<double>& heights, int width, int height,
                             const ErrorMeshOptions& options, ErrorMeshReport* report,
                             const std::vector<std::uint8_t>* foreground) {
  const auto start = std::chrono::steady_clock::now();
  if (width < 2 || height < 2 || heights.size() != static_cast<std::size_t>(width) * height)
    throw InvalidInputError("error_driven_mesh: heights must have width * height values");
  if (!(options.max_error > 0) && options.max_triangles == 0)
    throw InvalidInputError("error-driven meshing needs a largest error or a triangle budget");
  if (options.max_triangles != 0 && options.max_triangles < 2)
    throw InvalidInputError("the triangle budget must be at least 2 (got " +
                                std::to_string(options.max_triangles) + ")",
                            "triangles");
  auto centre = [&](int pixel) {
    return Kernel::Point_2((pixel % width) + 0.5, height - (pixel / width) - 0.5);
  };
  std::vector<int> inserted;  // pixel of each vertex, in insertion order
  // Pixels that are vertices are never candidates: their error is 0 up to rounding, and with a
  // bound below the rounding (1e-300) they were chosen again and again, each time growing the
  // lists (a 64 x 64 image took 1.6 GB and never finished). Every insertion now adds a new
  // pixel, so the loop ends after at most width * height of them.
  std::vector<std::uint8_t> is_vertex(heights.size(), 0);

  // Largest error over the pixel centres inside face f (edges included), and where.
  auto scan = [&](Delaunay::Face_handle f, int& worst_pixel) {
    double p[3][3];
    for (int k = 0; k < 3; ++k) {
      const auto& q = f->vertex(k)->point();
      const int pixel = inserted[static_cast<std::size_t>(f->vertex(k)->info())];
      p[k][0] = q.x();
      p[k][1] = q.y();
      p[k][2] = heights[static_cast<std::size_t>(pixel)];
    }
    const double det =
        (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1]);
    worst_pixel = -1;
    if (!(det > 0)) return 0.0;
    // The face's plane z = z0 + gx (x - x0) + gy (y - y0), evaluated along each row's span.
    const double e1x = p[1][0] - p[0][0], e1y = p[1][1] - p[0][1], e2x = p[2][0] - p[0][0],
                 e2y = p[2][1] - p[0][1];
    const double dz1 = p[1][2] - p[0][2], dz2 = p[2][2] - p[0][2];
    const double gx = (dz1 * e2y - dz2 * e1y) / det, gy = (e1x * dz2 - e2x * dz1) / det;
    const double min_y = std::min({p[0][1], p[1][1], p[2][1]}),
                 max_y = std::max({p[0][1], p[1][1], p[2][1]});
    const int r0 = std::max(0, static_cast<int>(std::ceil(height - max_y - 0.5 - 1e-9)));
    const int r1 = std::min(height - 1, static_cast<int>(std::floor(height - min_y - 0.5 + 1e-9)));
    double worst = 0;
    for (int r = r0; r <= r1; ++r) {
      const double y = height - r - 0.5;
      double xl = 1e300, xr = -1e300;
      for (int k = 0; k < 3; ++k) {
        const double* a = p[k];
        const double* b = p[(k + 1) % 3];
        const double lo = std::min(a[1], b[1]), hi = std::max(a[1], b[1]);
        if (y < lo - 1e-9 || y > hi + 1e-9) continue;
        if (hi - lo < 1e-12) {
          xl = std::min({xl, a[0], b[0]});
          xr = std::max({xr, a[0], b[0]});
        } else {
          const double t = std::clamp((y - a[1]) / (b[1] - a[1]), 0.0, 1.0);
          const double x = a[0] + t * (b[0] - a[0]);
          xl = std::min(xl, x);
          xr = std::max(xr, x);
        }
      }
      const int c0 = std::max(0, static_cast<int>(std::ceil(xl - 0.5 - 1e-9)));
      const int c1 = std::min(width - 1, static_cast<int>(std::floor(xr - 0.5 + 1e-9)));
      const double row_z = p[0][2] + gy * (y - p[0][1]) + gx * (c0 + 0.5 - p[0][0]);
      const double* h_row = heights.data() + static_cast<std::size_t>(r) * width;
      const std::uint8_t* vertex_row = is_vertex.data() + static_cast<std::size_t>(r) * width;
      for (int c = c0; c <= c1; ++c) {
        if (vertex_row[c]) continue;
        const double e = std::abs(row_z + gx * (c - c0) - h_row[c]);
        if (e > worst) {
          worst = e;
          worst_pixel = r * width + c;
        }
      }
    }
    return worst;
  };

  Delaunay dt;
  std::priority_queue<Candidate> queue;
  std::uint64_t next_id = 1;
  auto refresh_star = [&](Delaunay::Vertex_handle v) {
    auto circulator = dt.incident_faces(v), done = circulator;
    if (circulator == nullptr) return;
    do {
      if (!dt.is_infinite(circulator)) {
        Delaunay::Face_handle f = circulator;
        f->info().id = next_id++;
        int pixel = -1;
        const double e = scan(f, pixel);
        if (pixel >= 0 && e > 0) queue.push({e, f->info().id, pixel, f});
      }
    } while (++circulator != done);
  };
  for (int pixel : {0, width - 1, (height - 1) * width + width - 1, (height - 1) * width}) {
    is_vertex[static_cast<std::size_t>(pixel)] = 1;
    inserted.push_back(pixel);
    Delaunay::Vertex_handle v = dt.insert(centre(pixel));
    v->info() = static_cast<int>(inserted.size()) - 1;
  }
  for (auto f = dt.finite_faces_begin(); f != dt.finite_faces_end(); ++f) {
    f->info().id = next_id++;
    int pixel = -1;
    const double e = scan(f, pixel);
    if (pixel >= 0 && e > 0) queue.push({e, f->info().id, pixel, f});
  }

  ErrorMeshReport local;
  ErrorMeshReport& rep = report ? *report : local;
  rep = ErrorMeshReport{};
  // Progress: the larger of the share of the triangle budget used and the share of the way,
  // in log(error), from the first error down to the bound; reported in steps of about 1%.
  const double first_error = queue.empty() ? 0.0 : queue.top().error;
  double reported = 0;
  auto progress = [&](double error) {
    if (!options.progress) return;
    double f = 0;
    if (options.max_triangles > 0)
      f = static_cast<double>(dt.number_of_faces()) / static_cast<double>(options.max_triangles);
    if (options.max_error > 0 && first_error > options.max_error && error > 0)
      f = std::max(f, std::log(first_error / error) / std::log(first_error / options.max_error));
    f = std::clamp(f, 0.0, 0.99);
    if (f >= reported + 0.01) {
      reported = f;
      options.progress("error mesh", f);
    }
  };
  while (!queue.empty()) {
    const Candidate top = queue.top();
    if (top.face->info().id != top.id) {
      queue.pop();  // the face was replaced since
      continue;
    }
    if (options.max_error > 0 && top.error <= options.max_error) break;
    if (options.max_triangles > 0 && dt.number_of_faces() >= options.max_triangles) break;
    queue.pop();
    is_vertex[static_cast<std::size_t>(top.pixel)] = 1;
    inserted.push_back(top.pixel);
    Delaunay::Vertex_handle v = dt.insert(centre(top.pixel), top.face);
    v->info() = static_cast<int>(inserted.size()) - 1;
    ++rep.insertions;
    refresh_star(v);
    if ((rep.insertions & 1023) == 0) progress(top.error);
  }
  // The largest remaining error: the first valid queue entry.
  while (!queue.empty() && queue.top().face->info().id != queue.top().id) queue.pop();
  rep.max_error = queue.empty() ? 0.0 : queue.top().error;

  ReliefMesh mesh;
  mesh.vertices.resize(static_cast<Eigen::Index>(inserted.size()), 3);
  for (std::size_t v = 0; v < inserted.size(); ++v) {
    const int pixel = inserted[v];
    mesh.vertices.row(static_cast<Eigen::Index>(v)) << (pixel % width) + 0.5,
        height - (pixel / width) - 0.5, heights[static_cast<std::size_t>(pixel)];
  }
  std::vector<std::array<int, 3>> faces;
  faces.reserve(dt.number_of_faces());
  for (auto f = dt.finite_faces_begin(); f != dt.finite_faces_end(); ++f) {
    std::array<int, 3> t = {f->vertex(0)->info(), f->vertex(1)->info(), f->vertex(2)->info()};
    if (options.cutout && foreground) {
      bool object = false;
      for (int k = 0; k < 3; ++k)
        object |=
            (*foreground)[static_cast<std::size_t>(inserted[static_cast<std::size_t>(t[k])])] != 0;
      if (!object) continue;
    }
    std::rotate(t.begin(), std::min_element(t.begin(), t.end()), t.end());
    faces.push_back(t);
  }
  std::sort(faces.begin(), faces.end());
  mesh.triangles.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (std::size_t f = 0; f < faces.size(); ++f)
    for (int k = 0; k < 3; ++k) mesh.triangles(static_cast<Eigen::Index>(f), k) = faces[f][k];
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return mesh;
}

PlanarMesh planar_mesh_of(const ReliefMesh& height_field, const NormalImage& image) {
  const Eigen::Index n = height_field.vertices.rows();
  PlanarMesh planar;
  planar.vertices = height_field.vertices.leftCols<2>();
  planar.triangles = height_field.triangles;
  planar.normals.resize(n, 3);
  planar.fixed.resize(static_cast<std::size_t>(n));
  for (Eigen::Index v = 0; v < n; ++v) {
    const double x = planar.vertices(v, 0), y = planar.vertices(v, 1);
    const int c = static_cast<int>(std::floor(x)),
              r = static_cast<int>(std::floor(image.height - y));
    if (!(c >= 0 && r >= 0 && c < image.width && r < image.height))
      throw InvalidInputError("a vertex of the height field lies outside the image");
    const bool object = image.foreground[image.index(c, r)] != 0;
    planar.fixed[static_cast<std::size_t>(v)] = object ? 0 : 1;
    planar.normals.row(v) =
        object ? sample_normal(image, x, y).transpose() : Eigen::RowVector3d(0, 0, 1);
  }
  return planar;
}

}  // namespace basrelief
