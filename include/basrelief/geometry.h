#pragma once
/// \file geometry.h
/// Small geometric queries on meshes that several stages and the tests share.

#include <vector>

#include "basrelief/types.h"

namespace basrelief {

/// Heights of a height-field mesh at the pixel centres of a width x height image
/// (METHOD.md coordinates), by linear interpolation in the triangle that covers each centre.
/// Centres no triangle covers get `outside`. Returns width * height values, row-major from the
/// top row. \warning The mesh's x, y must be in pixel units (before any output scaling).
std::vector<double> sample_heights_at_pixels(const ReliefMesh& mesh, int width, int height,
                                             double outside = 0.0);

/// Edge-use census of a triangle mesh, for watertightness checks.
struct EdgeCensus {
  std::size_t edges = 0;         ///< Distinct undirected edges.
  std::size_t boundary = 0;      ///< Used by one triangle.
  std::size_t non_manifold = 0;  ///< Used by more than two triangles.
  std::size_t inconsistent = 0;  ///< Used twice in the same direction (orientation flips).
  [[nodiscard]] bool closed_manifold() const {
    return boundary == 0 && non_manifold == 0 && inconsistent == 0;
  }
};
EdgeCensus count_edge_uses(const Triangles& triangles);

/// The boundary of a mesh as closed loops of vertex indices, each following the triangles'
/// orientation (the mesh lies to the left). A vertex where two loops touch appears in both.
std::vector<std::vector<int>> boundary_loops(const Triangles& triangles);

/// Signed volume enclosed by a closed, outward-oriented triangle mesh.
double signed_volume(const ReliefMesh& mesh);

}  // namespace basrelief
