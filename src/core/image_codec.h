#pragma once
// Image files as bytes in memory, shared by the reading (io) and writing (export) stages: a look
// at the header before anything is decoded, decoding (OpenCV for PNG, TIFF and the rest; OpenEXR
// for EXR) and encoding to a stream. No process state is touched (no environment variables, no
// logger levels, no codec thread pools).

#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <memory>
#include <string>
#include <vector>

namespace cv {
class Mat;
}

namespace basrelief::detail {

enum class FileFormat { Png, Tiff, Exr, Other };

/// What the header says, read without decoding any pixel.
struct ImageHeader {
  FileFormat format = FileFormat::Other;
  std::int64_t width = 0, height = 0;  ///< 0 when the format's header is not read here.
  int png_colour_type = -1;  ///< PNG only: 0 grey, 2 RGB, 3 palette, 4 grey+alpha, 6 RGBA.
};

/// Reads the header of PNG, TIFF and EXR files. For PNG it also walks every chunk and checks its
/// CRC up to IEND, since libpng prints to stderr on a damaged file before failing.
/// `name` is how messages refer to the bytes ("'normals.png'", "the image").
/// \throw IOError for a truncated or corrupt PNG, TIFF or EXR header.
ImageHeader read_image_header(const std::uint8_t* data, std::size_t size, const std::string& name);

enum class SampleDepth { U8, U16, F32, F64 };

/// Interleaved decoded samples; `data` lives as long as `owner`.
struct DecodedImage {
  int width = 0, height = 0, channels = 0;
  SampleDepth depth = SampleDepth::U8;
  bool bgr = false;  ///< Colour channels stored B, G, R (OpenCV) instead of R, G, B.
  const void* data = nullptr;
  std::size_t row_bytes = 0;  ///< Distance between the starts of two rows.
  std::shared_ptr<const void> owner;
};

/// Decodes the bytes of an image file as stored (channels and depth unchanged) or, with grey,
/// reduced to one channel (nonzero wherever the stored colour is nonzero, as a mask is read).
/// EXR: the R, G, B and A channels (or Y and A), as 32-bit floats.
/// \throw IOError when the bytes are not an image in a known format, or truncated.
/// \throw InvalidInputError for an EXR file whose channels are not colour ones.
DecodedImage decode_image(const std::uint8_t* data, std::size_t size, const std::string& name,
                          bool grey);

/// Encodes with OpenCV (`ext`: ".png", ".tif") and writes the bytes to `out`.
/// \throw IOError if encoding or the stream fails; `what` names the output in the message.
void write_with_opencv(std::ostream& out, const cv::Mat& image, const char* ext,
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
