#pragma once
// Image files as bytes in memory, shared by the reading (io) and writing (export, metrics) stages:
// a look at the header before anything is decoded, decoding (libpng for PNG, libtiff for TIFF,
// OpenEXR for EXR) and encoding to a stream. The codecs never print: libpng's and libtiff's
// messages go to handlers of each call's own, and become the message of the exception. No process
// state is touched (no environment variables, no global handlers, no logger levels).

#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

namespace basrelief::detail {

enum class FileFormat { Png, Tiff, Exr, Other };

/// What the header says, read without decoding any pixel.
struct ImageHeader {
  FileFormat format = FileFormat::Other;
  std::int64_t width = 0, height = 0;  ///< 0 when the format's header is not read here.
  int png_colour_type = -1;  ///< PNG only: 0 grey, 2 RGB, 3 palette, 4 grey+alpha, 6 RGBA.
};

/// Reads the header of PNG, TIFF and EXR files. For PNG it also walks every chunk and checks its
/// CRC up to IEND; for TIFF it checks that the strips or tiles lie inside the bytes: a truncated
/// file is refused as such before any decoder sees it.
/// `name` is how messages refer to the bytes ("'normals.png'", "the image").
/// \throw IOError for a truncated or corrupt PNG, TIFF or EXR header.
ImageHeader read_image_header(const std::uint8_t* data, std::size_t size, const std::string& name);

enum class SampleDepth { U8, U16, F32, F64 };

/// Interleaved samples of an image, rows from the top; colour channels in the order R, G, B, A
/// (1 channel: grey; 2: grey and alpha). 16-bit and float samples are in the machine's byte order.
struct ImageSamples {
  int width = 0, height = 0, channels = 0;
  SampleDepth depth = SampleDepth::U8;
  const void* data = nullptr;
  std::size_t row_bytes = 0;  ///< Distance between the starts of two rows.
  /// OpenEXR's Z channel (no colour): a distance from the camera, larger = farther.
  bool distance = false;
  /// PNG only: tEXt chunks (keyword, Latin-1 text) written before the image data.
  std::vector<std::pair<std::string, std::string>> text;
};

/// The samples of a packed buffer of T (std::uint8_t, std::uint16_t, float or double): rows of
/// width * channels samples without padding.
template <class T>
ImageSamples packed_samples(int width, int height, int channels, const T* data) {
  static_assert(std::is_same_v<T, std::uint8_t> || std::is_same_v<T, std::uint16_t> ||
                std::is_same_v<T, float> || std::is_same_v<T, double>);
  ImageSamples s;
  s.width = width;
  s.height = height;
  s.channels = channels;
  s.depth = std::is_same_v<T, std::uint8_t>    ? SampleDepth::U8
            : std::is_same_v<T, std::uint16_t> ? SampleDepth::U16
            : std::is_same_v<T, float>         ? SampleDepth::F32
                                               : SampleDepth::F64;
  s.data = data;
  s.row_bytes = static_cast<std::size_t>(width) * static_cast<std::size_t>(channels) * sizeof(T);
  return s;
}

/// Decoded samples; `data` lives as long as `owner`.
struct DecodedImage : ImageSamples {
  std::shared_ptr<const void> owner;
};

/// Decodes the bytes of a PNG, TIFF or EXR file as stored (channels and depth unchanged; a PNG
/// palette is expanded to RGB, its transparency to alpha, grey below 8 bits to 8) or, with grey,
/// reduced to one channel (the largest of the colour channels, so nonzero wherever the stored
/// colour is nonzero, as a mask is read; alpha is ignored).
/// TIFF: 8/16-bit unsigned or 32/64-bit float samples, 1-2 channels (grey, alpha) or 3-4 (RGB,
/// alpha), in strips or tiles, interleaved or in planes, any compression libtiff decodes.
/// EXR: the R, G, B and A channels (or Y and A), as 32-bit floats.
/// Images of more than max_pixels are refused before their samples are allocated.
/// \throw IOError when the bytes are not an image in one of these formats, truncated or damaged.
/// \throw InvalidInputError for an image over max_pixels (parameter "max_pixels"), a TIFF layout
///        other than the above, an EXR file whose channels are not colour ones.
DecodedImage decode_image(const std::uint8_t* data, std::size_t size, const std::string& name,
                          bool grey, std::uint64_t max_pixels);

/// Encodes `image` as a PNG (8/16-bit, 1-4 channels; zlib compressed) or a TIFF (8/16-bit or
/// 32/64-bit float, 1-4 channels; LZW compressed, strips); the extra channel of 2 or 4 is alpha.
/// \throw IOError if encoding fails; `what` names the output in the message ("the heightmap").
std::vector<std::uint8_t> encode_image(FileFormat format, const ImageSamples& image,
                                       const std::string& what);

/// encode_image, then the bytes written to `out`.
/// \throw IOError if encoding or the stream fails.
void write_image(std::ostream& out, FileFormat format, const ImageSamples& image,
                 const std::string& what);

/// Writes a scan-line EXR image of 32-bit float channels (ZIP compressed, as OpenCV wrote them):
/// `interleaved` holds width * height * names.size() values, row-major from the top.
/// \throw IOError if the stream fails.
void write_exr(std::ostream& out, int width, int height, const std::vector<std::string>& names,
               const std::vector<float>& interleaved, const std::string& what);

/// The whole content of a regular file. \throw IOError when missing, not a file, unreadable or
/// empty; `name` is how messages refer to it.
std::vector<std::uint8_t> read_file_bytes(const std::string& path, const std::string& name);

}  // namespace basrelief::detail
