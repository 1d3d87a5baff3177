#pragma once
/// \file io.h
/// Reading inputs: normal images and depth images (PNG 8/16-bit, TIFF, OpenEXR) with their masks,
/// and meshes.

#include <array>
#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <memory>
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

/// How the background (height 0) of an image is found.
enum class BackgroundMode {
  /// A mask if one is given; else alpha < 0.5 if the image has a non-opaque alpha channel; else
  /// the border-connected region of the border's uniform colour (the colour at least a quarter
  /// of the border holds, the most frequent one, compared exactly: the same sample values);
  /// else none. Depth images also take their NaN pixels before the border rule.
  Auto,
  None,  ///< Every pixel is object (alpha is ignored; a depth image's NaN pixels stay background).
  Mask,  ///< The mask, which must be given.
  Colour,  ///< Every pixel of Background::colour, wherever it lies.
};

/// The background asked for: a mode and, for Colour, the colour.
struct Background {
  BackgroundMode mode = BackgroundMode::Auto;
  /// Colour mode: R, G, B channel values in [0, 1]. A pixel matches when every channel is within
  /// half an 8-bit step (0.5 / 255) of it: an 8-bit colour matches exactly, and the 16-bit and
  /// float values that round to it. A depth image takes a grey colour (R = G = B) only.
  std::array<double, 3> colour{0, 0, 0};
};

/// Parses "auto", "none", "mask", a colour name ("white", "black", "grey"/"gray" = 128),
/// "#rrggbb" (hex) or "r,g,b" (0-255 each).
/// \throw InvalidInputError (parameter "background") for anything else.
Background parse_background(const std::string& text);

/// "auto", "none", "mask" or the colour as "#rrggbb".
std::string background_name(const Background& background);

struct LoadOptions {
  NormalY normal_y = NormalY::Auto;
  /// How the background is found; a mask (below) is only read in Auto and Mask modes.
  Background background;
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
};

/// What load_normal_image found and decided, for the user and the report.
struct LoadReport {
  int channels = 0;  ///< Channels in the file or the samples (3 or 4).
  int bits = 0;      ///< 8, 16, 32 (float) or 64 (double).
  /// "alpha", "mask", "rule" (the border's uniform colour), "colour" (given) or "none".
  std::string background_from;
  std::size_t foreground_pixels = 0;
  std::size_t background_pixels = 0;
  /// The background's colour (R, G, B in [0, 1]) for "rule" and "colour", else empty.
  std::vector<double> background_colour;
  /// Human-readable: what the background is and why, e.g. "auto: the border's uniform colour
  /// (255, 255, 255), 4800 pixels".
  std::string background_decision;
  /// What the user should know (one line each), e.g. a border that looks like a background but
  /// is not uniform.
  std::vector<std::string> warnings;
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

/// Reads a label image (layers of ji2014, methods.h): any PNG, TIFF or EXR of the given size,
/// grey or colour; each distinct value (the colour channels together, alpha ignored) is one
/// label. Labels are numbered 0, 1, ... in the order their first pixel is met (row-major from the
/// top). Returns width * height labels. `max_pixels` is checked from the header, before decoding.
/// \throw IOError if the file is missing, unreadable, truncated or not an image.
/// \throw InvalidInputError for an image of another size than width x height (parameter
///        "ji.layers"), or over max_pixels.
std::vector<std::uint32_t> load_label_image(const std::string& path, int width, int height,
                                            std::size_t max_pixels = std::size_t{1} << 24);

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
/// Background: as options.background says (BackgroundMode): by default the mask if one is given;
/// else alpha < 0.5 if there is a non-opaque alpha channel; else the border-connected region of
/// the border's uniform colour; else none.
/// \throw InvalidInputError for null data or a size that does not match, channels other than 3
///        or 4, NaN/inf values, more than max_pixels pixels, fewer than 2 x 2, a mask of another
///        size or given more than one way, Mask mode without a mask or a mask with None or Colour
///        (parameter "background"), or an image with no foreground at all.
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

/// How a depth image's values become heights (see load_depth_image).
struct DepthLoadOptions {
  /// How the background is found (BackgroundMode; Colour takes a grey colour, R = G = B).
  Background background;
  /// An optional mask (nonzero = object), which overrides alpha, NaN and the background rule.
  /// Give it at most one way, as LoadOptions' mask.
  std::string mask_path;
  std::vector<std::uint8_t> mask_file_bytes;
  std::vector<std::uint8_t> mask_pixels;  ///< width * height flags, row-major from the top.
  /// Larger values are nearer the viewer; with invert, smaller ones are (a distance image).
  bool invert = false;
  /// Height of one grey step (integer images) or of one unit (float images), in pixels of
  /// height. 0 = automatic: integer images: the whole code range (255 or 65535 steps) is half the
  /// image's longer side; float images: 1 (values are pixels, as `render --depth` writes EXR),
  /// unless every object value lies in [0, 1] (a normalised map): then 1.0 is half the longer
  /// side, as for integers.
  double depth_scale = 0;
  /// Images with more pixels than this are refused, from the header where it tells (PNG, TIFF,
  /// EXR), before anything is decoded.
  std::size_t max_pixels = std::size_t{1} << 24;
};

/// What load_depth_image found and decided.
struct DepthLoadReport {
  int channels = 0;             ///< In the file or the samples: 1, 2 (grey + alpha), 3 or 4.
  int bits = 0;                 ///< 8, 16, 32 (float) or 64 (double).
  std::string background_from;  ///< "mask", "alpha", "nan", "rule", "colour" or "none".
  std::size_t foreground_pixels = 0;
  std::size_t background_pixels = 0;
  std::string background_decision;      ///< Human-readable: what the background is and why.
  std::size_t nan_pixels = 0;           ///< NaN values (always background).
  double depth_scale = 0;               ///< Pixels of height per unit of value, as used.
  std::string depth_scale_from;         ///< How it was chosen, for the user.
  double ground = 0;                    ///< The value (after invert) at height 0.
  double value_min = 0, value_max = 0;  ///< Of the object's values (after invert).
  /// The values were OpenEXR's Z channel, a distance (larger = farther): read inverted, unless
  /// invert was asked for.
  bool distance_channel = false;
  /// What the user should know (one line each), e.g. an object mostly below its background.
  std::vector<std::string> warnings;
};

/// Reads a depth image file: the file's bytes through decode_depth_image. Messages name the file.
/// \throw IOError if the file is missing, unreadable, truncated or not an image.
/// \throw InvalidInputError as decode_depth_image.
DepthImage load_depth_image(const std::string& path, const DepthLoadOptions& options = {},
                            DepthLoadReport* report = nullptr);

/// Decodes a depth image from the bytes of an 8/16-bit PNG (grey, grey + alpha, or RGB(A) with
/// R = G = B), an 8/16-bit or 32-bit float TIFF, or an OpenEXR file (its Y channel, R = G = B, or a
/// Z channel alone: a distance, so read inverted), and finds its background, as
/// depth_image_from_samples does. \throw IOError if the bytes are empty, truncated, corrupt or not
/// an image. \throw InvalidInputError as depth_image_from_samples, and for too many pixels in the
/// header.
DepthImage decode_depth_image(const std::uint8_t* data, std::size_t size,
                              const DepthLoadOptions& options = {},
                              DepthLoadReport* report = nullptr);

/// A depth image from raw samples (channels 1, 2 = grey + alpha, 3 or 4 with R = G = B), with the
/// same rules as the files. Values v become heights (v' - ground) * depth_scale, with v' = v, or
/// -v with invert, and ground the background's value (the rule) or else the smallest object v'
/// (always the latter for an OpenEXR Z channel, whose background is the far plane).
/// Background: the mask if given; else alpha < 0.5 if there is a non-opaque alpha channel; else
/// the NaN pixels if there are any; else the border-connected constant value: the value held by
/// at least a quarter of the border pixels (the most frequent one) and every pixel of that value
/// connected to the border through such pixels. NaN pixels are background whatever the rule.
/// options.background changes the rule as for normal images (Colour: a grey value, matched within
/// half an 8-bit step of its [0, 1] value; for floats, the value itself within 0.5/255).
/// \throw InvalidInputError for null data or a size that does not match, other channel counts,
///        colour (R, G, B differ), infinite values, more than max_pixels pixels, fewer than 2 x 2,
///        a mask of another size or given more than one way, a depth_scale that is not > 0 and
///        finite (parameter "depth_scale"), heights too large for a float, or no foreground.
/// \throw IOError if a mask file cannot be read.
DepthImage depth_image_from_samples(const PixelSamples& samples,
                                    const DepthLoadOptions& options = {},
                                    DepthLoadReport* report = nullptr);

/// What an image holds, for front ends that take either.
enum class ImageKind { Normals, Depth };

/// Normals or depth: 1 or 2 channels (grey, grey + alpha) are depth; 3 or 4 are normals unless
/// R = G = B at every pixel (a grey picture saved as colour), which is depth. Decodes the image
/// only when its header does not tell (PNG's colour type does, except for RGB).
/// \throw IOError and InvalidInputError as decode_depth_image.
ImageKind image_kind(const std::uint8_t* data, std::size_t size,
                     std::size_t max_pixels = std::size_t{1} << 24);
/// The same for a file.
ImageKind image_kind(const std::string& path, std::size_t max_pixels = std::size_t{1} << 24);

/// An image file decoded once, then read as what it holds. A front end that takes either kind
/// would otherwise decode the file to tell which (image_kind) and again to read it: 25 ms of a
/// 1024 px run.
class ImageFile {
 public:
  /// Reads and decodes `path` (PNG, TIFF or EXR).
  /// \throw IOError and InvalidInputError as load_depth_image, max_pixels included.
  explicit ImageFile(const std::string& path, std::size_t max_pixels = std::size_t{1} << 24);
  ~ImageFile();
  ImageFile(ImageFile&&) noexcept;
  ImageFile& operator=(ImageFile&&) noexcept;

  /// What image_kind says of the file.
  [[nodiscard]] ImageKind kind() const;
  /// What load_normal_image(path, options, report) gives, without decoding again.
  /// \throw as load_normal_image.
  [[nodiscard]] NormalImage normal_image(const LoadOptions& options = {},
                                         LoadReport* report = nullptr) const;
  /// What load_depth_image(path, options, report) gives, without decoding again.
  /// \throw as load_depth_image.
  [[nodiscard]] DepthImage depth_image(const DepthLoadOptions& options = {},
                                       DepthLoadReport* report = nullptr) const;

 private:
  struct Impl;  // the decoded samples and header (src/io/image_input.h)
  std::unique_ptr<Impl> impl_;
};

/// Reads a triangle mesh (OBJ, PLY, STL, OFF, glTF/GLB) with Assimp, identical vertices joined.
/// \throw IOError if unreadable; InvalidInputError if it has no triangles.
ReliefMesh read_mesh(const std::string& path);

}  // namespace basrelief
