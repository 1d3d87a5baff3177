#pragma once
/// \file metrics.h
/// How far a relief lands from a reference relief (paper Sec. 5, Eq. 8; METHOD.md Evaluation).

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

}  // namespace basrelief
