#pragma once
// The PNG (libpng) and TIFF (libtiff) codecs behind decode_image and encode_image, and the checks
// they share. Each returns samples as image_codec.h describes them.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/image_codec.h"

namespace basrelief::detail {

DecodedImage decode_png(const std::uint8_t* data, std::size_t size, const std::string& name,
                        std::uint64_t max_pixels);
std::vector<std::uint8_t> encode_png(const ImageSamples& image, const std::string& what);
/// decode_png's path for the common PNG, without libpng: not interlaced, 8 or 16 bits, grey,
/// grey and alpha, RGB or RGBA, no palette or tRNS chunk, every CRC right. nullopt for any other
/// file, damaged ones included (libpng then decodes it or says what is wrong).
/// \throw InvalidInputError as check_image_size, for a common PNG over max_pixels.
std::optional<DecodedImage> decode_common_png(const std::uint8_t* data, std::size_t size,
                                              const std::string& name, std::uint64_t max_pixels);

DecodedImage decode_tiff(const std::uint8_t* data, std::size_t size, const std::string& name,
                         std::uint64_t max_pixels);
std::vector<std::uint8_t> encode_tiff(const ImageSamples& image, const std::string& what);

/// \throw InvalidInputError (parameter "max_pixels") when width * height > max_pixels, IOError
/// when a side is not positive or beyond what an int holds.
void check_image_size(std::int64_t width, std::int64_t height, std::uint64_t max_pixels,
                      const std::string& name);

/// row_bytes * height, or std::bad_alloc when that does not fit in memory's address range.
std::size_t image_bytes(std::size_t row_bytes, std::int64_t height);

/// Bytes of one sample.
std::size_t sample_size(SampleDepth depth);

/// A library message (libpng's, libtiff's) on one line and without a trailing full stop.
std::string tidy_message(const char* message);

}  // namespace basrelief::detail
