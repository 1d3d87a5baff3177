// Label images: the layers of ji2014, one label per distinct pixel value.

#include <cstring>
#include <unordered_map>

#include "basrelief/io.h"
#include "core/image_codec.h"
#include "io/image_input.h"

namespace basrelief {

std::vector<std::uint32_t> load_label_image(const std::string& path, int width, int height,
                                            std::size_t max_pixels) {
  const std::string name = "layers image '" + path + "'";
  const std::vector<std::uint8_t> bytes = detail::read_file_bytes(path, name);
  const auto wrong_size = [&](std::int64_t w, std::int64_t h) {
    return InvalidInputError(name + " is " + std::to_string(w) + " x " + std::to_string(h) +
                                 " but the normal image is " + std::to_string(width) + " x " +
                                 std::to_string(height),
                             "ji.layers");
  };
  // The size is checked from the header first, so that a huge file is refused before decoding.
  const detail::ImageHeader header = detail::read_image_header(bytes.data(), bytes.size(), name);
  if (header.width > 0 && (header.width != width || header.height != height))
    throw wrong_size(header.width, header.height);
  const detail::DecodedImage image =
      detail::decode_image(bytes.data(), bytes.size(), name, false, max_pixels);
  if (image.width != width || image.height != height) throw wrong_size(image.width, image.height);
  // Colour channels only: grey (1), grey + alpha (2), RGB (3), RGBA (4).
  const int colours = image.channels >= 3 ? 3 : 1;
  std::vector<std::uint32_t> labels(static_cast<std::size_t>(width) *
                                    static_cast<std::size_t>(height));
  std::unordered_map<std::uint64_t, std::uint32_t> numbers;
  const auto read = [&](auto sample) {
    using T = decltype(sample);
    for (int r = 0; r < height; ++r) {
      const T* row = reinterpret_cast<const T*>(static_cast<const char*>(image.data) +
                                                static_cast<std::size_t>(r) * image.row_bytes);
      for (int c = 0; c < width; ++c) {
        // The samples' bits side by side (at most 3 x 16 bits, or a hash of float bits).
        std::uint64_t key = 0;
        for (int k = 0; k < colours; ++k) {
          const T v = row[static_cast<std::ptrdiff_t>(c) * image.channels + k];
          std::uint64_t bits = 0;
          std::memcpy(&bits, &v, sizeof(T));
          key = sizeof(T) <= 2 ? (key << 16) | bits : key * 0x9E3779B97F4A7C15ull ^ bits;
        }
        const auto [it, fresh] = numbers.emplace(key, static_cast<std::uint32_t>(numbers.size()));
        labels[static_cast<std::size_t>(r) * width + c] = it->second;
      }
    }
  };
  switch (image.depth) {
    case detail::SampleDepth::U8:
      read(std::uint8_t{});
      break;
    case detail::SampleDepth::U16:
      read(std::uint16_t{});
      break;
    case detail::SampleDepth::F32:
      read(float{});
      break;
    case detail::SampleDepth::F64:
      read(double{});
      break;
  }
  return labels;
}

}  // namespace basrelief
