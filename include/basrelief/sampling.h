#pragma once
/// \file sampling.h
/// Turning a normal image into a planar triangle mesh: the full pixel grid, the feature-aware
/// adaptive resampling of the paper's Sec. 3, and error-driven meshing of a solved height field.

#include <span>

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
  /// Fill PlanarMesh::normals with the pixels' normals; false leaves them empty (a caller that
  /// reads the image's own saves 24 bytes a pixel: 400 MB at 4096 x 4096).
  bool normals = true;
};

/// The pixel grid as a planar mesh: a vertex at every pixel centre (METHOD.md's coordinates),
/// two triangles per quad of four neighbouring centres, vertex normals = pixel normals,
/// background vertices fixed. A plaque of W x H pixels has W*H vertices and 2(W-1)(H-1) facets.
/// \throw InvalidInputError if the image has no foreground.
PlanarMesh full_grid_mesh(const NormalImage& image, const GridMeshOptions& options = {});

/// See AdaptiveMeshOptions::density_scale.
constexpr double kDefaultDensityScale = 2.87;

/// Facets of full_grid_mesh(image, options) and how many of them touch the object, counted
/// without building the mesh (for facet ratios against full resolution).
struct GridFacetCount {
  std::size_t facets = 0, object_facets = 0;
};
GridFacetCount count_grid_facets(const NormalImage& image, const GridMeshOptions& options = {});

/// Options of the feature-aware adaptive mesh (paper Sec. 3, METHOD.md stage 3).
struct AdaptiveMeshOptions {
  /// Sites per unit of density: the mesh gets about density_scale * sum(rho) vertices. The
  /// default puts k = 5/9 at the paper's 36% of the full-resolution object facets on average
  /// over the shared models rendered at 1024 px (README "Calibration").
  double density_scale = kDefaultDensityScale;
  /// Lloyd iterations at most; they stop earlier once the CVT energy falls by less than 0.5%.
  /// (Measured on the owl map and the armadillo: the relief stops changing after 2-3.)
  int cvt_iterations = 3;
  /// Also measure the CVT energy after the last Lloyd iteration (AdaptiveMeshReport::cvt_energy's
  /// last value): a labelling pass as long as an iteration (a quarter of the relaxation at the
  /// default 3), which changes nothing in the mesh. The pipeline asks for it only for a report.
  bool final_cvt_energy = true;
  std::uint64_t seed = 1;  ///< Seeding is deterministic for a given seed.
  /// Keep only the object and the fixed rim around it (else the whole image, a plaque).
  bool cutout = false;
  /// Plaque background: site spacing at most this fraction of the distance to the object. The
  /// background is flat at 0, so it needs triangles only to grade the mesh away from the outline
  /// (the paper's point: sparse background); rho alone would mesh it nearly as finely as the
  /// object.
  double background_grading = 0.5;
  /// Hears ("resample", fraction < 1) after seeding and each Lloyd iteration; the caller
  /// brackets the stage with 0 and 1 (one stage may span several meshings).
  ProgressCallback progress;
};

/// What adaptive_mesh did.
struct AdaptiveMeshReport {
  std::size_t sites = 0;       ///< Vertices of the mesh.
  std::size_t anchors = 0;     ///< Sites fixed in place: the outline's pixels, image border.
  double predicted_sites = 0;  ///< density_scale * sum(rho) over the meshed region.
  int cvt_iterations = 0;      ///< Lloyd iterations done.
  /// sum rho |p - site(p)|^2 before each iteration, and after the last one when it stopped the
  /// relaxation or with AdaptiveMeshOptions::final_cvt_energy.
  std::vector<double> cvt_energy;
  double seconds_seeding = 0, seconds_cvt = 0, seconds_delaunay = 0;
};

/// The feature-aware planar mesh: sites seeded from the density `rho` (width * height values, as
/// from density_from_distance), moved by weighted Lloyd iterations (object and background sites
/// each within their own region), then Delaunay-triangulated (CGAL). Every pixel on either side
/// of the outline is a site fixed in place (object pixels free in height, background ones held
/// at 0), so no triangle crosses the outline and the mesh covers every object pixel centre.
/// Vertex normals are bilinear samples of the image.
/// \throw InvalidInputError for an image without object pixels or a density of the wrong size.
PlanarMesh adaptive_mesh(const NormalImage& image, const std::vector<float>& rho,
                         const AdaptiveMeshOptions& options = {},
                         AdaptiveMeshReport* report = nullptr);
/// The same mesh from a density given away: it is reused for the background's and freed before
/// the triangulation (4 bytes a pixel less at the meshing's peak). `rho` is left empty.
PlanarMesh adaptive_mesh(const NormalImage& image, std::vector<float>&& rho,
                         const AdaptiveMeshOptions& options = {},
                         AdaptiveMeshReport* report = nullptr);

/// adaptive_mesh with the density scale chosen for about `target_facets` facets: the count grows
/// about linearly with the scale, so a few secant steps on log(facets) against log(scale),
/// starting from options.density_scale, land within `tolerance` (relative) of the target, after
/// at most `max_rounds` meshings. `rounds` (may be null) receives the meshings done and
/// `density_scale` (may be null) the scale of the mesh returned.
/// \throw InvalidInputError if target_facets < 2, or as adaptive_mesh.
PlanarMesh adaptive_mesh_with_facets(const NormalImage& image, const std::vector<float>& rho,
                                     const AdaptiveMeshOptions& options, std::size_t target_facets,
                                     AdaptiveMeshReport* report = nullptr, int* rounds = nullptr,
                                     double* density_scale = nullptr, double tolerance = 0.02,
                                     int max_rounds = 8);

/// Facets with at least one vertex free to move (not fixed): the object's part of a mesh.
std::size_t count_object_facets(const PlanarMesh& mesh);

/// Which diagonal error-driven meshing gives a quadrilateral of two triangles.
enum class ErrorMeshTriangulation {
  /// Flip an edge when the Delaunay rule asks for it, and also when the flip lowers the
  /// quadrilateral's largest error: 13-23% fewer triangles than Delaunay for the same bound on
  /// the shared models' heightmaps, with long thin triangles along cliffs and ridges.
  DataDependent,
  /// Delaunay; of a cocircular quadrilateral's two diagonals, the one with the smaller largest
  /// error (about 2% fewer triangles than keeping the older edge, as hmm does).
  Delaunay,
};

/// Stop rules of error-driven meshing (at least one must be set) and its triangulation.
/// Images from this many pixels are meshed in two pieces by default (ErrorMeshOptions::pieces).
inline constexpr std::size_t kErrorMeshPiecesMinPixels = std::size_t{1} << 18;

struct ErrorMeshOptions {
  double max_error = 0;  ///< Stop once no pixel is farther than this (heights' units); 0 = off.
  std::size_t max_triangles = 0;  ///< Stop once the mesh has this many triangles; 0 = off.
  bool cutout = false;            ///< Drop triangles that cover only background.
  ErrorMeshTriangulation triangulation = ErrorMeshTriangulation::DataDependent;
  /// Pieces meshed side by side (one a thread), 1 or 2; 0 = automatic: 2 for a bound or a budget
  /// (not both) on images of kErrorMeshPiecesMinPixels or more, else 1. Two pieces share a column
  /// of vertices (the seam: simplified to the bound on its own, or for a budget to its share,
  /// 1.5 sqrt(budget / 2 * height / width) vertices), so the mesh is the same whatever the number
  /// of threads: for a bound a few percent larger than in one piece and within the same bound;
  /// for a budget the greedy insertion over both pieces at once (always into the piece whose
  /// worst error is the larger, the first on a tie), the budget's count exactly (or one more) and
  /// not the one piece's mesh. Two pieces take a budget of at least 8 triangles a seam vertex.
  int pieces = 0;
  /// Hears ("error mesh", fraction < 1): the larger of the triangles made over the budget and
  /// the logarithmic way from the first error down to the bound; the caller brackets the stage.
  ProgressCallback progress;
};

struct ErrorMeshReport {
  double max_error = 0;        ///< Largest |mesh - heights| over all pixel centres at the end.
  std::size_t insertions = 0;  ///< Points inserted after the four corners (and the seam's).
  int pieces = 1;              ///< Meshed side by side (ErrorMeshOptions::pieces).
  double seconds = 0;
};

/// The smallest mesh of a height field for an error bound or a triangle budget: greedy insertion
/// after Garland and Heckbert (1995), always inserting the pixel centre with the largest vertical
/// error (one candidate per triangle in a priority queue), into a triangulation whose diagonals
/// follow options.triangulation. Vertices sit at pixel centres with their exact heights, so
/// background vertices are exactly 0, flat regions take two triangles, and the bound holds on both
/// sides of a silhouette. `heights`: width * height values, row-major from the top. Deterministic.
/// \throw InvalidInputError if neither stop rule is set or sizes do not match.
ReliefMesh error_driven_mesh(std::span<const double> heights, int width, int height,
                             const ErrorMeshOptions& options, ErrorMeshReport* report = nullptr,
                             const std::vector<std::uint8_t>* foreground = nullptr);

/// The planar mesh under a height field made by error_driven_mesh from an image's relief: the
/// same vertices (x, y) and triangles, vertices over background pixels fixed, object vertices
/// with the image's normal there (sample_normal), background ones (0, 0, 1).
/// \throw InvalidInputError if a vertex lies outside the image.
PlanarMesh planar_mesh_of(const ReliefMesh& height_field, const NormalImage& image);

/// Unit normal at (x, y) by bilinear interpolation of the image's pixel normals (METHOD.md
/// stage 4), renormalised; clamped to the image.
Eigen::Vector3d sample_normal(const NormalImage& image, double x, double y);

}  // namespace basrelief
