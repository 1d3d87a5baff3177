#pragma once
/// \file sampling.h
/// Turning a normal image into a planar triangle mesh: the full pixel grid here; the
/// feature-aware adaptive resampling of the paper's Sec. 3 comes with issue 3.

#include "basrelief/types.h"

namespace basrelief {

/// Which diagonal splits each pixel quad into two triangles.
enum class GridDiagonal {
  Rising,   ///< From lower-left to upper-right (x and y both increase): "/" as the image is seen.
  Falling,  ///< From upper-left to lower-right: "\" as the image is seen.
};

struct GridMeshOptions {
  /// Keep only the object and a one-pixel rim of background vertices (default: the whole image,
  /// a plaque with the object raised from a flat ground).
  bool cutout = false;
  GridDiagonal diagonal = GridDiagonal::Rising;
};

/// The pixel grid as a planar mesh: a vertex at every pixel centre (METHOD.md's coordinates),
/// two triangles per quad of four neighbouring centres, vertex normals = pixel normals,
/// background vertices fixed. A plaque of W x H pixels has W*H vertices and 2(W-1)(H-1) facets.
/// \throw InvalidInputError if the image has no foreground.
PlanarMesh full_grid_mesh(const NormalImage& image, const GridMeshOptions& options = {});

}  // namespace basrelief
