#pragma once
/// \file metrics.h
/// How good a relief is: how far it lands from a reference relief (the height error on the pixel
/// grid, and the paper's vertex-to-surface distance D_H of Sec. 5, Eq. 8), and how well its
/// surface reproduces the input normals (the appearance error). Pictures of these errors are in
/// heatmap.h.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "basrelief/types.h"

namespace basrelief {

/// Height differences at the object's pixel centres, as fractions of the reference's height
/// range (the paper's D_H divided by the bounding-box diagonal makes any flat relief look
/// perfect, so heights are compared in height-range terms).
struct HeightError {
  double rms = 0, max = 0, p99 = 0;  ///< Over all object pixels.
  double rms_near_outline = 0;       ///< Over object pixels within 5 px of the background.
  double rms_interior = 0;           ///< Over the other object pixels.
  double reference_range = 0;        ///< max - min of the reference heights (pixels).
  std::size_t pixels = 0;
};

/// Compares `relief` (pixel units), linearly interpolated at every object pixel centre, with
/// `reference` heights (width * height values, row-major from the top) over the pixels where
/// `foreground` is set. \throw InvalidInputError on mismatched sizes.
HeightError height_error(const ReliefMesh& relief, const std::vector<double>& reference,
                         const std::vector<std::uint8_t>& foreground, int width, int height);

// ---------------------------------------------------------------------------------------------
// The paper's metric (Eq. 8)

/// Distances from the vertices of one mesh to the surface of another (one direction of Eq. 8).
struct SurfaceDistance {
  /// #V of `from`: each vertex's distance to the nearest point of `to`'s surface, in the meshes'
  /// length units.
  std::vector<double> per_vertex;
  double max = 0, mean = 0, rms = 0;  ///< Over per_vertex, in the meshes' units.
  /// Length of the diagonal of `to`'s axis-aligned bounding box (the paper's normalisation).
  double diagonal = 0;
  /// max, mean and rms divided by `diagonal` (0 when the diagonal is 0).
  double max_relative = 0, mean_relative = 0, rms_relative = 0;
  std::size_t reference_triangles = 0;  ///< Non-degenerate triangles of `to` measured against.
};

/// Eq. 8 exactly: for every vertex of `from` (used by a triangle or not), the Euclidean distance
/// to the nearest point of the surface of `to`: point-to-triangle (the nearest point may lie
/// inside a triangle or on an edge), not vertex-to-vertex. Zero-area triangles of `to` are
/// skipped (their points lie on their edges, which are shared with their neighbours in any mesh
/// this library makes). Both meshes must be in the same units and frame; nothing is aligned.
/// An AABB tree over `to`'s triangles; vertices are queried in parallel.
/// \throw InvalidInputError if `from` has no vertices, `to` has no triangle of non-zero area,
///        or a coordinate is not finite.
SurfaceDistance surface_distance(const ReliefMesh& from, const ReliefMesh& to);

/// The surface `to` of surface_distance, prepared once (its AABB tree) to measure many meshes
/// against it, as when every level of detail is compared with one full-resolution relief: the
/// tree of a 1024 px plaque (1.8M triangles) takes longer to build than a level's queries.
/// Keeps its own copy of the mesh. Queries only read it, so one reference may serve several
/// threads at once.
class SurfaceDistanceReference {
 public:
  /// \throw InvalidInputError if `to` has no triangle of non-zero area, a bad vertex index or a
  ///        coordinate that is not finite.
  explicit SurfaceDistanceReference(const ReliefMesh& to);
  ~SurfaceDistanceReference();
  SurfaceDistanceReference(SurfaceDistanceReference&&) noexcept;
  SurfaceDistanceReference& operator=(SurfaceDistanceReference&&) noexcept;

  /// surface_distance(from, to), the same numbers, without building the tree again.
  /// \throw InvalidInputError if `from` has no vertices or a coordinate that is not finite.
  [[nodiscard]] SurfaceDistance distance_from(const ReliefMesh& from) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The two-sided Hausdorff distance: both directions of Eq. 8.
struct SymmetricSurfaceDistance {
  SurfaceDistance forward;   ///< From `mesh`'s vertices to `reference`'s surface.
  SurfaceDistance backward;  ///< From `reference`'s vertices to `mesh`'s surface.
  double max = 0;            ///< max(forward.max, backward.max).
  double max_relative = 0;   ///< max divided by the diagonal of `reference`'s bounding box.
};

/// surface_distance in both directions. \throw as surface_distance (for either direction).
SymmetricSurfaceDistance symmetric_surface_distance(const ReliefMesh& mesh,
                                                    const ReliefMesh& reference);

/// Length of the diagonal of the axis-aligned bounding box of a mesh's vertices (0 if empty).
double bounding_box_diagonal(const ReliefMesh& mesh);

// ---------------------------------------------------------------------------------------------
// The appearance error

/// How a written relief relates to its own pixel frame (METHOD.md coordinates: x, y in pixels
/// with the image's pixel centres at (col + 0.5, height - row - 0.5), z in pixels of height):
/// written = pixel frame scaled by xy_scale in x and y (about the origin) and by z_scale in z,
/// then moved by offset. These are a relief report's heights.xy_scale, heights.z_scale and
/// heights.offset (ReliefLevel's fields).
struct ReliefFrame {
  double xy_scale = 1;  ///< Output units per pixel in x and y.
  double z_scale = 1;   ///< Output height units per pixel of height.
  /// Added to every coordinate after scaling (an origin other than the image's), output units.
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
};

/// The frame of a relief written by this library, fitted from the mesh alone when its report is
/// not at hand. The relief's outermost vertices are pixel centres (plaque and cut-out, every mesh
/// mode), so xy_scale is the largest factor that puts the top surface's extreme x and y on pixel
/// centres inside the image while its x, y range still covers every object pixel centre of
/// `foreground` (width * height flags, row-major from the top). Heights cannot be told apart
/// from the mesh alone: z_scale = xy_scale, which is exact unless the relief was rescaled to a
/// target height (scale.height, `--height`); see best_height_scale for that case.
/// \warning Fitting assumes the relief's frame was only scaled (as apply_output_scale does),
///          never moved or turned.
/// \throw InvalidInputError if the mesh has no upward-facing triangle, the sizes do not match,
///        or no scale puts the mesh over the image's pixel grid (then the report is needed).
ReliefFrame fit_relief_frame(const ReliefMesh& written, const std::vector<std::uint8_t>& foreground,
                             int width, int height);

/// The relief surface of a written relief, back in its pixel frame: the triangles whose normals
/// point up (+z), which is the whole of a height-field relief and the top of a solid made by
/// make_solid (its walls are vertical and its bottom faces down), with x, y divided by
/// frame.xy_scale and z by frame.z_scale; vertices no kept triangle uses are dropped.
/// \throw InvalidInputError if no triangle points up or a scale is not > 0.
ReliefMesh relief_top_surface(const ReliefMesh& written, const ReliefFrame& frame = {});

struct AppearanceOptions {
  /// Keep the per-pixel angles (AppearanceError::degrees); off saves width * height floats.
  bool keep_field = true;
};

/// Angles between a relief's surface normals and the normal image it was made from, over the
/// object's pixels, in degrees.
struct AppearanceError {
  double mean = 0, median = 0, p95 = 0, max = 0, rms = 0;  ///< Degrees, over the measured pixels.
  std::size_t pixels = 0;                                  ///< Object pixels measured.
  std::size_t uncovered = 0;  ///< Object pixels no triangle of the relief covers (not measured).
  /// With keep_field: width * height angles in degrees, row-major from the top row; NaN on the
  /// background and on uncovered pixels.
  std::vector<float> degrees;
};

/// The appearance error of a relief against a normal image: for every object pixel, the angle
/// between the input normal and the relief's normal over that pixel. The relief's normal over a
/// pixel is the mean of its facets' unit normals over the pixel's square, weighted by the area
/// each facet covers there: where one facet covers the whole pixel (the adaptive mesh's large
/// triangles) that is the facet's normal; on the full pixel grid, whose vertices sit on the pixel
/// centres, it is what a point at the centre cannot give. It is also the normal the pixel's
/// Lambertian shading shows (the mean of n.l over the pixel is m.l). The relief must be a height
/// field in its own pixel frame (lift of a planar mesh, or relief_top_surface of a written one).
/// \throw InvalidInputError if the image has no pixels or no object pixel.
AppearanceError appearance_error(const ReliefMesh& relief, const NormalImage& image,
                                 const AppearanceOptions& options = {});

/// The factor s that, applied to the relief's heights, best matches the image's slopes: least
/// squares of s * grad(z) - (-n_x / n_z, -n_y / n_z) over object pixels whose input slope is at
/// most `max_slope` (silhouette slopes are clamped by the solve and would dominate the sum);
/// grad(z) is the pixel's area-weighted mean gradient, as in appearance_error. For a relief
/// written with a target height and no report: divide its z_scale by s to measure its shape, not
/// its height. Returns 1 if no pixel has a slope.
/// \throw InvalidInputError as appearance_error.
double best_height_scale(const ReliefMesh& relief, const NormalImage& image,
                         double max_slope = 5.0);

}  // namespace basrelief
