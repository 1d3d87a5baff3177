#pragma once
/// \file methods.h
/// Reliefs from a depth image: the heightmap filters, the depth itself as the relief ("direct"),
/// and the two depth-based methods the paper compares itself with, Weyrich et al. 2007
/// (gradient-domain compression) and Sun et al. 2009 (adaptive histogram equalisation), as
/// ../shared/paper/baselines.md digests them. Steps marked "(our reading of the paper)" are
/// reconstructions: the digest could not read those papers' method sections.
///
/// Each method returns heights on the pixel grid: width * height values, row-major from the top
/// row (the vertex order of the full plaque grid, full_grid_mesh), in pixels, background 0, the
/// same as the paper pipeline's full-resolution heights. make_relief (pipeline.h) meshes them
/// like the paper's relief: the full grid, error-driven meshing, solid, heightmap, report.

#include <string>
#include <vector>

#include "basrelief/reconstruct.h"
#include "basrelief/types.h"

namespace basrelief {

/// How the relief's heights are computed.
enum class Method {
  /// The paper's: normals -> mesh -> global blending (pipeline.h). On a depth image it runs on
  /// the depth's normals (normals_from_depth).
  Paper,
  /// The (filtered) depth is the relief: a heightmap straight to a mesh.
  Direct,
  /// Weyrich, Deng, Barnes, Rusinkiewicz, Finkelstein 2007: gradient-domain compression.
  Weyrich2007,
  /// Sun, Rosin, Martin, Langbein 2009: adaptive histogram equalisation.
  Sun2009,
  /// Schüller, Panozzo, Sorkine-Hornung 2014: the 3D model deformed along the view rays
  /// (schuller2014.h); needs a model (make_relief's ReliefMesh overload).
  Schuller2014,
};

/// "paper", "direct", "weyrich2007", "sun2009" or "schuller2014".
const char* method_name(Method method);

/// The heightmap filters a heightmap mesher's user expects, applied to the depth first.
struct DepthFilter {
  /// Gaussian blur of the heights, standard deviation in pixels (0 = off). Normalised over the
  /// object, so the background neither bleeds in nor moves.
  double blur_sigma = 0;
  /// Heights h >= 0 become top * (h / top)^gamma with top the highest one (1 = off); < 1 lifts
  /// the low parts, > 1 presses them down. Negative heights are mapped alike by |h|.
  double gamma = 1;
};

/// Checks the filter before any work. \throw InvalidInputError as filter_depth.
void validate(const DepthFilter& filter);

/// The filtered depth image (blur, then gamma); the background stays 0.
/// \throw InvalidInputError for a negative or non-finite sigma (parameter
///        "depth_filter.blur_sigma"), a gamma that is not > 0 ("depth_filter.gamma"), or arrays
///        that do not match the size.
DepthImage filter_depth(const DepthImage& depth, const DepthFilter& filter);

/// The normal image of a depth image: central differences of the heights (in pixels, y up),
/// one-sided next to the background and the image border, n = (-dz/dx, -dz/dy, 1) normalised;
/// background pixels (0, 0, 1).
/// \throw InvalidInputError if the arrays do not match the size.
NormalImage normals_from_depth(const DepthImage& depth);

/// The normal normals_from_depth gives pixel (col, row) (row 0 at the top), without the image.
/// \throw InvalidInputError if the pixel is outside or the arrays do not match the size.
Eigen::Vector3f depth_normal_at(const DepthImage& depth, int col, int row);

/// The heights of `depth` as they are (Method::Direct): width * height values, background 0.
Eigen::VectorXd direct_heights(const DepthImage& depth);

/// Parameters of Weyrich et al. 2007, named as the paper names them (digest section 1). Heights
/// are in pixels, so gradients are slopes (pixels of height per pixel) and alpha and tau act on
/// slopes whatever the image size; that normalisation is our choice (the digest notes that the
/// paper's alpha and tau depend on one).
struct Weyrich2007Options {
  /// Compression of the gradient magnitude: C(x) = ln(1 + alpha x) / alpha (digest: 10).
  double alpha = 10;
  /// Silhouette threshold: gradients steeper than tau are occlusions and are removed (no
  /// authoritative default; 5, about 79 degrees, is well above in-surface slopes away from
  /// grazing and below a depth jump of a rendered scene).
  double tau = 5;
  /// (Our reading of the paper.) The "small, fixed-size" step left at a silhouette: its gradient
  /// becomes silhouette_step * g / |g| instead of 0. Default 0, as the reimplementations do.
  double silhouette_step = 0;
  /// (Our reading of the paper.) Unsharp masking of the compressed gradients,
  /// g' = g + gain * (g - G_sigma * g), the blur normalised over valid gradients (no silhouette,
  /// no background). gain 0 = off.
  double unsharp_sigma = 4;  ///< pixels
  double unsharp_gain = 1;
  /// The Poisson solve (the global blending solver with beta = 0 on the pixel grid).
  SolverKind solver = SolverKind::Auto;
  double tolerance = 1e-7;
  int max_iterations = 2000;
};

/// Checks options before any work. \throw InvalidInputError naming the field ("weyrich.alpha").
void validate(const Weyrich2007Options& options);

/// Weyrich et al. 2007 on a depth image: forward-difference gradients (0 across the background),
/// silhouettes removed (|g| > tau), attenuation C(|g|) g / |g|, unsharp masking, then the
/// least-squares integration of the processed gradients with the background held at 0: the
/// paper pipeline's blending solve on the full pixel grid (gradient energy, beta = 0), whose
/// energy on the grid is the masked Poisson energy of the digest's section 0 (each pixel edge
/// weighted once, the image border's edges half). Heights in pixels, background 0; with no
/// background the lowest point is put at 0. `report` (may be null) gets the solve's figures.
/// \throw InvalidInputError as validate or for a depth image without foreground; SolverError.
Eigen::VectorXd weyrich2007(const DepthImage& depth, const Weyrich2007Options& options = {},
                            SolveReport* report = nullptr);

/// Parameters of Sun et al. 2009 (digest section 2). Everything marked there [U] is our reading
/// of the paper: the weights, the window sizes, the clip and the bins.
struct Sun2009Options {
  /// Window sizes, as fractions of the image's longer side; the relief is the average of the
  /// equalisations over them. A fraction >= 1 is one window over the whole image (global
  /// histogram equalisation). Each is a grid of tiles of that size whose mappings are
  /// interpolated bilinearly between tile centres (Zuiderveld's CLAHE), which stands for a
  /// sliding window of about that size at a cost independent of it. Tiles are at least 8 pixels
  /// (and large enough that their mappings take at most 2^25 values). Empty = the default: an
  /// eighth, a quarter and a half.
  std::vector<double> windows;
  /// Clip factor c: each bin of a window's histogram is held to c times the mean bin, the excess
  /// spread evenly over all bins until none exceeds it (so the mapping's slope is at most c times
  /// the linear one). 1 = the linear rescale; 0 = no clipping (plain AHE).
  double clip = 3;
  int bins = 1024;  ///< Histogram bins over the object's height range.
  /// Gradient weights: a pixel counts w = (min(|grad h|, slope_cap) + weight_floor)^weight_power
  /// in its window's histogram, |grad h| by central differences in pixels (one-sided at the
  /// background). 0 = unit weights (plain histogram equalisation).
  double weight_power = 1;
  double weight_floor = 0.05;  ///< So that flat regions still map.
  double slope_cap = 5;        ///< Steeper pixels (occlusions) weigh as this slope.
  /// Output height in pixels: the relief spans [0, height] over the object. 0 = 4% of the
  /// image's longer side.
  double height = 0;
};

/// Checks options before any work. \throw InvalidInputError naming the field ("sun.clip").
void validate(const Sun2009Options& options);

/// Sun et al. 2009 on a depth image: the object's heights normalised to [0, 1], then per window
/// size the weighted, clipped histogram equalisation, the results averaged and scaled to
/// `height`. Background 0. Costs O(pixels + tiles * bins) per window size.
/// \throw InvalidInputError as validate or for a depth image without foreground.
Eigen::VectorXd sun2009(const DepthImage& depth, const Sun2009Options& options = {});

}  // namespace basrelief
