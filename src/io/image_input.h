#pragma once
// What the image readers of the io stage share (normal images and depth images): a view of
// interleaved samples, size limits, and masks given in one of three ways.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "basrelief/io.h"
#include "core/image_codec.h"

namespace basrelief {

/// An ImageFile's decoding: its name for messages ("'PATH'"), header and samples.
struct ImageFile::Impl {
  std::string name;
  detail::ImageHeader header;
  detail::DecodedImage decoded;
};

}  // namespace basrelief

namespace basrelief::detail {

/// Interleaved samples, whatever they came from (a decoded file, a caller's array): every image
/// is built from one of these, so files and arrays are read alike.
struct SampleView {
  const void* data = nullptr;
  std::size_t row_bytes = 0;
  int width = 0, height = 0, channels = 0;
  SampleType type = SampleType::UInt8;
  FloatEncoding encoding = FloatEncoding::Auto;
  bool distance = false;  ///< A distance image by its format's convention (OpenEXR's Z).
};

SampleType sample_type_of(SampleDepth depth);
/// The samples of a decoded file (valid while `decoded` lives).
SampleView view_of(const DecodedImage& decoded);
std::size_t sample_bytes(SampleType type);

/// "NAME is W x H pixels, more than the limit of N".
std::string too_many_pixels(const std::string& name, std::int64_t w, std::int64_t h,
                            std::size_t max_pixels);
bool exceeds(std::int64_t w, std::int64_t h, std::size_t max_pixels);

/// A mask given as a file, the bytes of one, or per-pixel flags (at most one of them).
struct MaskSource {
  const std::string& path;
  const std::vector<std::uint8_t>& file_bytes;
  const std::vector<std::uint8_t>& pixels;
  std::size_t max_pixels;  ///< A mask file larger than this is refused before it is decoded.
  [[nodiscard]] bool given() const {
    return !path.empty() || !file_bytes.empty() || !pixels.empty();
  }
};

template <class Options>
MaskSource mask_source(const Options& options) {
  return {options.mask_path, options.mask_file_bytes, options.mask_pixels, options.max_pixels};
}

/// \throw InvalidInputError if the mask is given more than one way.
void check_mask_given_once(const MaskSource& mask);
template <class Options>
void check_mask_given_once(const Options& options) {
  check_mask_given_once(mask_source(options));
}

/// \throw InvalidInputError if `samples` has no data or a size that is not positive; `name`
/// names the image in the message.
void require_sample_grid(const PixelSamples& samples, const std::string& name);

/// The samples as a view, after the checks every reader of caller-given samples makes: data, a
/// positive size, at most `max_pixels` pixels (checked before any size is computed from them) and
/// as many bytes as width x height x channels samples take. `samples.channels` must be positive.
/// \throw InvalidInputError naming the image (`name`) and, for max_pixels, the parameter.
SampleView checked_sample_view(const PixelSamples& samples, const std::string& name,
                               std::size_t max_pixels);

/// Flags 1 = object from the mask, which must be width x height; `image` names the image in
/// messages ("the normal image").
/// \throw InvalidInputError for a mask of another size; IOError if its file cannot be read.
std::vector<std::uint8_t> mask_from_source(const MaskSource& mask, int width, int height,
                                           const std::string& image);
template <class Options>
std::vector<std::uint8_t> mask_from_options(const Options& options, int width, int height,
                                            const std::string& image) {
  return mask_from_source(mask_source(options), width, height, image);
}

}  // namespace basrelief::detail
