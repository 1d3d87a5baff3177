#pragma once
/// \file io.h
/// Reading inputs: normal images (PNG 8/16-bit, TIFF, OpenEXR) with their masks, and meshes.

#include <cstddef>
#include <string>

#include "basrelief/types.h"

namespace basrelief {

/// Which way the green channel of a normal image points.
enum class NormalY {
  Up,    ///< OpenGL style: green = +y up (METHOD.md's convention).
  Down,  ///< DirectX style: green = +y down; flipped on load.
  Auto,  ///< Decided from the data: the sign that makes the slope field closer to curl-free.
};

struct LoadOptions {
  NormalY normal_y = NormalY::Auto;
  /// Optional mask image (any format, nonzero = object); overrides alpha and the background rule.
  std::string mask_path;
  /// Images with more pixels than this are refused (memory grows ~ 500 bytes a pixel).
  std::size_t max_pixels = std::size_t{1} << 24;
  /// Smallest n_z kept; normals below are clamped to it (they are counted as repaired).
  float min_normal_z = 0.02f;
  /// Angle in degrees within which a border-connected pixel near (0,0,1) counts as background.
  double background_angle_deg = 2.0;
};

/// What load_normal_image found and decided, for the user and the report.
struct LoadReport {
  int channels = 0;             ///< Channels in the file (3 or 4).
  int bits = 0;                 ///< 8, 16 or 32 (float).
  std::string background_from;  ///< "alpha", "mask", "rule" or "none".
  std::size_t foreground_pixels = 0;
  std::size_t repaired_pixels = 0;  ///< Foreground normals renormalised or clamped.
  bool flipped_y = false;           ///< True when y was flipped (Down, or Auto decided so).
  std::string normal_y_decision;    ///< Human-readable: what was decided and why.
  double curl_as_up = 0;            ///< RMS curl of the slope field read as y-up (Auto only).
  double curl_as_down = 0;          ///< The same with y flipped (Auto only).
};

/// Reads a normal image and its background.
/// Background: alpha < 0.5 if the image has a non-opaque alpha channel; else the mask file if
/// given; else pixels with normal (0,0,0) or within background_angle_deg of (0,0,1) that are
/// connected to the image border.
/// \throw IOError if the file is missing, unreadable, truncated or not an image.
/// \throw InvalidInputError for 1- or 2-channel images, NaN/inf values, too many pixels, a mask
///        of another size, or an image with no foreground at all.
NormalImage load_normal_image(const std::string& path, const LoadOptions& options = {},
                              LoadReport* report = nullptr);

/// RMS of the discrete curl of the slope field (-n_x/n_z, -n_y/n_z) over 2x2 foreground blocks,
/// slopes clamped to max_slope. With flip_y the normals' y is negated first.
/// An integrable (true) normal field has curl near 0; the wrong y convention usually does not.
double slope_curl_rms(const NormalImage& image, bool flip_y, double max_slope = 5.0);

/// Writes a normal image as PNG (8 or 16 bits, with alpha = foreground) or EXR (float, [0,1]
/// encoding). Written to a temporary file, then renamed.
/// \throw IOError if it cannot be written; InvalidInputError for an unknown extension.
void save_normal_image(const std::string& path, const NormalImage& image, int bits = 16);

/// Reads a triangle mesh (OBJ, PLY, STL, OFF, glTF/GLB) with Assimp, identical vertices joined.
/// \throw IOError if unreadable; InvalidInputError if it has no triangles.
ReliefMesh read_mesh(const std::string& path);

}  // namespace basrelief
