#pragma once
/// \file io.h
/// Reading inputs: normal images (PNG 8/16-bit, TIFF, OpenEXR) with their masks, and meshes.

#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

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
  /// An optional mask (nonzero = object), which overrides alpha and the background rule. Give it
  /// at most one way: an image file, the bytes of one, or a ready per-pixel array. A colour mask
  /// is object wherever any of its colour channels is nonzero (its alpha is not read).
  std::string mask_path;                      ///< Mask image file (PNG, TIFF or EXR).
  std::vector<std::uint8_t> mask_file_bytes;  ///< The bytes of such a file.
  std::vector<std::uint8_t> mask_pixels;      ///< width * height flags, row-major from the top.
  /// Images with more pixels than this are refused (memory grows ~ 500 bytes a pixel). Files are
  /// checked from their header, before anything is decoded (PNG, TIFF, EXR).
  std::size_t max_pixels = std::size_t{1} << 24;
  /// Smallest n_z kept; normals below are clamped to it (they are counted as repaired).
  float min_normal_z = 0.02f;
  /// Angle in degrees within which a border-connected pixel near (0,0,1) counts as background.
  double background_angle_deg = 2.0;
};

/// What load_normal_image found and decided, for the user and the report.
struct LoadReport {
  int channels = 0;             ///< Channels in the file or the samples (3 or 4).
  int bits = 0;                 ///< 8, 16, 32 (float) or 64 (double).
  std::string background_from;  ///< "alpha", "mask", "rule" or "none".
  std::size_t foreground_pixels = 0;
  std::size_t repaired_pixels = 0;  ///< Foreground normals renormalised or clamped.
  bool flipped_y = false;           ///< True when y was flipped (Down, or Auto decided so).
  std::string normal_y_decision;    ///< Human-readable: what was decided and why.
  double curl_as_up = 0;            ///< RMS curl of the slope field read as y-up (Auto only).
  double curl_as_down = 0;          ///< The same with y flipped (Auto only).
};

/// Reads a normal image file and its background: the file's bytes through decode_normal_image.
/// Messages name the file.
/// \throw IOError if the file is missing, unreadable, truncated or not an image.
/// \throw InvalidInputError as decode_normal_image.
NormalImage load_normal_image(const std::string& path, const LoadOptions& options = {},
                              LoadReport* report = nullptr);

/// Decodes a normal image from the `size` bytes of a PNG (8/16-bit), TIFF (8/16-bit or float
/// samples, strips or tiles, any compression libtiff decodes) or OpenEXR file and finds its
/// background, as normal_image_from_samples does. PNG, TIFF and EXR sizes are checked against
/// max_pixels from the header, before decoding. EXR: the R, G, B (and A) channels, as floats.
/// \throw IOError if the bytes are empty, truncated, corrupt or not a PNG, TIFF or EXR image.
/// \throw InvalidInputError as normal_image_from_samples, for an image whose header shows 1
///        or 2 channels or too many pixels, and for a TIFF of palette, CMYK, YCbCr, white-is-zero,
///        signed or sub-byte samples.
NormalImage decode_normal_image(const std::uint8_t* data, std::size_t size,
                                const LoadOptions& options = {}, LoadReport* report = nullptr);

/// The type of each sample of PixelSamples.
enum class SampleType { UInt8, UInt16, Float32, Float64 };

/// How float samples hold a normal (integer samples always hold c in [0, 1] scaled to the type's
/// range, read as 2c - 1).
enum class FloatEncoding {
  Auto,        ///< As float files are read: channel values c in [0,1] (2c - 1), unless some
               ///< value is below -0.001: then the components themselves.
  Unit,        ///< Channel values c in [0,1], read as components 2c - 1.
  Components,  ///< The components (x, y, z) themselves, in [-1,1].
};

/// Interleaved samples in memory, e.g. a C-ordered numpy array of shape (height, width, channels).
/// Channels are R, G, B (x, y, z) and optionally A, which is in [0,1] (scaled to the integer
/// type's range) whatever the encoding.
struct PixelSamples {
  /// height * width * channels samples, row-major from the top; read during the call, not kept.
  const void* data = nullptr;
  std::size_t size_bytes = 0;  ///< Bytes at data: height * width * channels * sizeof(sample).
  int width = 0;
  int height = 0;
  int channels = 3;  ///< 3 (RGB) or 4 (RGBA).
  SampleType type = SampleType::UInt8;
  FloatEncoding float_encoding = FloatEncoding::Auto;  ///< For Float32 and Float64 only.
};

/// A normal image from raw samples, with the same decoding, background rule, repairs and
/// y-convention decision as the files (one implementation serves both).
/// Background: the mask if one is given in options; else alpha < 0.5 if there is a non-opaque
/// alpha channel; else pixels with normal (0,0,0), black, or within background_angle_deg of
/// (0,0,1) that are connected to the image border.
/// \throw InvalidInputError for null data or a size that does not match, channels other than 3
///        or 4, NaN/inf values, more than max_pixels pixels, fewer than 2 x 2, a mask of another
///        size or given more than one way, or an image with no foreground at all.
/// \throw IOError if a mask file cannot be read.
NormalImage normal_image_from_samples(const PixelSamples& samples, const LoadOptions& options = {},
                                      LoadReport* report = nullptr);

/// RMS of the discrete curl of the slope field (-n_x/n_z, -n_y/n_z) over 2x2 foreground blocks,
/// slopes clamped to max_slope. With flip_y the normals' y is negated first.
/// An integrable (true) normal field has curl near 0; the wrong y convention usually does not.
double slope_curl_rms(const NormalImage& image, bool flip_y, double max_slope = 5.0);

/// Image file formats of the writers that take a stream.
enum class ImageFormat { Png, Tiff, Exr };

/// The format of a path's extension: .png, .tif/.tiff or .exr (any case).
/// \throw InvalidInputError for another extension.
ImageFormat image_format_of(const std::string& path);

/// Writes a normal image as PNG or TIFF (8 or 16 bits, with alpha = foreground) or EXR (32-bit
/// float R, G, B, A in the [0,1] encoding) to a stream; background pixels are written (0,0,0,0).
/// \throw InvalidInputError for bits other than 8 or 16 (PNG, TIFF); IOError if the stream fails.
void save_normal_image(std::ostream& out, const NormalImage& image, ImageFormat format,
                       int bits = 16);

/// The same to a file, the format chosen by the extension; written to a temporary file, then
/// renamed. \throw IOError if it cannot be written; InvalidInputError for an unknown extension.
void save_normal_image(const std::string& path, const NormalImage& image, int bits = 16);

/// Reads a triangle mesh (OBJ, PLY, STL, OFF, glTF/GLB) with Assimp, identical vertices joined.
/// \throw IOError if unreadable; InvalidInputError if it has no triangles.
ReliefMesh read_mesh(const std::string& path);

}  // namespace basrelief
