#pragma once
/// \file edit.h
/// Editing a normal image with brush strokes, as the paper's workflow edits it in a paint
/// program: each brush changes the normals (or the object mask) near a stroke, and a relief
/// session (pipeline.h) re-solves from the edited image.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "basrelief/types.h"

namespace basrelief {

/// What a stroke does to the pixels it covers.
enum class Brush {
  Flatten,  ///< Tilts normals toward (0, 0, 1): the relief flattens there.
  Smooth,   ///< Blends normals toward their neighbourhood's mean: fine detail fades.
  /// Adds the slopes of a smooth bump of height strength * radius (pixels) centred on the
  /// stroke: normals tilt away from the stroke's line and the relief rises under it. Exactly the
  /// gradient of a height field, so an integration of the edited normals rises by that bump.
  Raise,
  Lower,    ///< Raise with the bump's sign reversed: the relief sinks under the stroke.
  Erase,    ///< Makes the pixels background (height 0, normal (0, 0, 1)).
  Restore,  ///< Puts back the pixels (normals and mask) of an original image.
};

/// "flatten", "smooth", "raise", "lower", "erase" or "restore".
/// \throw InvalidInputError (parameter "brush") for anything else.
Brush parse_brush(const std::string& text);
/// The name parse_brush reads.
const char* brush_name(Brush brush);

/// One stroke: a brush dragged along a polyline.
struct Stroke {
  Brush brush = Brush::Raise;
  /// The stroke's centre line in image coordinates (x = column, y = row, pixels, y **down** as
  /// a paint program has it; pixel (c, r)'s centre is (c + 0.5, r + 0.5)). One point is a dab.
  std::vector<Eigen::Vector2d> points;
  double radius = 16;  ///< Pixels; the brush's weight falls smoothly to 0 at this distance.
  /// In [0, 1]: how far Flatten and Smooth go at the centre line (1 = all the way), and the
  /// bump's height as a fraction of the radius for Raise and Lower. Erase and Restore ignore it.
  double strength = 0.5;
};

/// The pixels a stroke changed: columns [col0, col1) and rows [row0, row1). Empty when
/// col0 >= col1 or row0 >= row1.
struct PixelBox {
  int col0 = 0, row0 = 0, col1 = 0, row1 = 0;
  [[nodiscard]] bool empty() const { return col0 >= col1 || row0 >= row1; }
};

/// The brush's weight at distance d from the stroke's line: (1 - (d / radius)^2)^2 inside the
/// radius, 0 outside. Pixels where it is 0 are never changed.
double brush_weight(double distance, double radius);

/// Applies a stroke to `image` in place. Only pixels within `radius` of the line change; their
/// normals stay unit vectors, and background pixels keep (0, 0, 1). Flatten, Smooth, Raise and
/// Lower change object pixels only (the mask is kept); Erase and Restore change the mask.
/// `original` (Restore only) is the image to restore from, of the same size. Returns the box of
/// pixels that may have changed (clipped to the image).
/// \throw InvalidInputError for an image whose arrays do not match its size, no points or
///        non-finite ones (parameter "points"), a radius not > 0 ("radius"), a strength outside
///        [0, 1] ("strength"), or Restore without an original of the same size ("original").
PixelBox apply_stroke(NormalImage& image, const Stroke& stroke,
                      const NormalImage* original = nullptr);

}  // namespace basrelief
