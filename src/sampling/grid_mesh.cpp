#include <algorithm>
#include <array>

#include "basrelief/sampling.h"

namespace basrelief {

GridFacetCount count_grid_facets(const NormalImage& image, const GridMeshOptions& options) {
  const int w = image.width, h = image.height;
  GridFacetCount count;
  const std::uint8_t* fg = image.foreground.data();
  for (int r = 0; r + 1 < h; ++r)
    for (int c = 0; c + 1 < w; ++c) {
      const std::size_t a = static_cast<std::size_t>(r) * w + c, b = a + 1, d = a + w, e = d + 1;
      // The two triangles of the quad share the diagonal; each has one corner of its own.
      const bool rising = options.diagonal == GridDiagonal::Rising;
      const bool diagonal_object = rising ? (fg[d] || fg[b]) : (fg[a] || fg[e]);
      const int touching = rising ? (diagonal_object || fg[a]) + (diagonal_object || fg[e])
                                  : (diagonal_object || fg[d]) + (diagonal_object || fg[b]);
      count.object_facets += static_cast<std::size_t>(touching);
      count.facets += options.cutout ? static_cast<std::size_t>(touching) : 2;
    }
  return count;
}

PlanarMesh full_grid_mesh(const NormalImage& image, const GridMeshOptions& options) {
  const int w = image.width, h = image.height;
  if (w < 2 || h < 2) throw InvalidInputError("the image must be at least 2 x 2 pixels");
  if (std::find(image.foreground.begin(), image.foreground.end(), 1) == image.foreground.end())
    throw InvalidInputError("the image has no foreground pixels");

  // Each quad's corners: a = (c, r), b = (c+1, r), d = (c, r+1), e = (c+1, r+1); row r+1 is
  // below row r. Counter-clockwise seen from +z (y up) means a -> d -> e and so on.
  auto quad_triangles = [&](int c, int r, int out[2][3]) {
    const int a = r * w + c, b = a + 1, d = a + w, e = d + 1;
    if (options.diagonal == GridDiagonal::Rising) {  // diagonal d-b
      const int t0[3] = {a, d, b}, t1[3] = {b, d, e};
      std::copy(t0, t0 + 3, out[0]);
      std::copy(t1, t1 + 3, out[1]);
    } else {  // diagonal a-e
      const int t0[3] = {a, d, e}, t1[3] = {a, e, b};
      std::copy(t0, t0 + 3, out[0]);
      std::copy(t1, t1 + 3, out[1]);
    }
  };

  const std::size_t n = image.pixel_count();
  // A plaque keeps every pixel in order, so its vertex i is pixel i and needs no index maps.
  std::vector<int> keep_vertex(options.cutout ? n : 0, 0);
  // Triangles in pixel indices; at most two per quad, compacted in place for a cut-out.
  Triangles triangles(2 * static_cast<Eigen::Index>(w - 1) * (h - 1), 3);
  Eigen::Index count_triangles = 0;
  for (int r = 0; r + 1 < h; ++r) {
    for (int c = 0; c + 1 < w; ++c) {
      int t[2][3];
      quad_triangles(c, r, t);
      for (auto& tri : t) {
        if (options.cutout &&
            !(image.foreground[tri[0]] || image.foreground[tri[1]] || image.foreground[tri[2]]))
          continue;
        triangles.row(count_triangles++) << tri[0], tri[1], tri[2];
        if (options.cutout) keep_vertex[tri[0]] = keep_vertex[tri[1]] = keep_vertex[tri[2]] = 1;
      }
    }
  }

  std::vector<int> new_index(options.cutout ? n : 0, -1);
  int count = options.cutout ? 0 : static_cast<int>(n);
  if (options.cutout)
    for (std::size_t i = 0; i < n; ++i)
      if (keep_vertex[i]) new_index[i] = count++;

  PlanarMesh mesh;
  mesh.vertices.resize(count, 2);
  if (options.normals) mesh.normals.resize(count, 3);
  mesh.fixed.resize(static_cast<std::size_t>(count));
  for (int r = 0; r < h; ++r) {
    for (int c = 0; c < w; ++c) {
      const std::size_t i = image.index(c, r);
      const int v = options.cutout ? new_index[i] : static_cast<int>(i);
      if (v < 0) continue;
      mesh.vertices.row(v) << c + 0.5, h - r - 0.5;
      if (options.normals) mesh.normals.row(v) = image.normals[i].cast<double>().transpose();
      mesh.fixed[static_cast<std::size_t>(v)] = image.foreground[i] ? 0 : 1;
    }
  }
  if (count_triangles != triangles.rows()) triangles.conservativeResize(count_triangles, 3);
  if (options.cutout)
    for (Eigen::Index f = 0; f < count_triangles; ++f)
      for (int k = 0; k < 3; ++k) triangles(f, k) = new_index[triangles(f, k)];
  mesh.triangles = std::move(triangles);
  return mesh;
}

}  // namespace basrelief
