#include "io/image_input.h"

namespace basrelief::detail {

SampleType sample_type_of(SampleDepth depth) {
  switch (depth) {
    case SampleDepth::U8:
      return SampleType::UInt8;
    case SampleDepth::U16:
      return SampleType::UInt16;
    case SampleDepth::F32:
      return SampleType::Float32;
    case SampleDepth::F64:
      break;
  }
  return SampleType::Float64;
}

SampleView view_of(const DecodedImage& decoded) {
  SampleView view;
  view.data = decoded.data;
  view.row_bytes = decoded.row_bytes;
  view.width = decoded.width;
  view.height = decoded.height;
  view.distance = decoded.distance;
  view.channels = decoded.channels;
  view.type = sample_type_of(decoded.depth);
  return view;
}

std::size_t sample_bytes(SampleType type) {
  switch (type) {
    case SampleType::UInt8:
      return 1;
    case SampleType::UInt16:
      return 2;
    case SampleType::Float32:
      return 4;
    case SampleType::Float64:
      break;
  }
  return 8;
}

std::string too_many_pixels(const std::string& name, std::int64_t w, std::int64_t h,
                            std::size_t max_pixels) {
  return name + " is " + std::to_string(w) + " x " + std::to_string(h) +
         " pixels, more than the limit of " + std::to_string(max_pixels);
}

bool exceeds(std::int64_t w, std::int64_t h, std::size_t max_pixels) {
  return static_cast<std::uint64_t>(w) * static_cast<std::uint64_t>(h) > max_pixels;
}

std::vector<std::uint8_t> mask_from_source(const MaskSource& options, int width, int height,
                                           const std::string& image) {
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  const std::string image_size = std::to_string(width) + " x " + std::to_string(height);
  if (!options.pixels.empty()) {
    if (options.pixels.size() != n)
      throw InvalidInputError("the mask has " + std::to_string(options.pixels.size()) +
                                  " values but " + image + " has " + image_size + " pixels",
                              "mask_pixels");
    std::vector<std::uint8_t> fg(n);
    for (std::size_t i = 0; i < n; ++i) fg[i] = options.pixels[i] ? 1 : 0;
    return fg;
  }
  const bool from_file = !options.path.empty();
  const std::string name = from_file ? "mask '" + options.path + "'" : "the mask";
  const char* field = from_file ? "mask_path" : "mask_file_bytes";
  std::vector<std::uint8_t> file_bytes;
  if (from_file) file_bytes = detail::read_file_bytes(options.path, name);
  const std::vector<std::uint8_t>& bytes = from_file ? file_bytes : options.file_bytes;
  const auto wrong_size = [&](std::int64_t w, std::int64_t h) {
    return InvalidInputError(name + " is " + std::to_string(w) + " x " + std::to_string(h) +
                                 " but " + image + " is " + image_size,
                             field);
  };
  // Checked from the header first, so that a huge mask is refused before it is decoded.
  const detail::ImageHeader header = detail::read_image_header(bytes.data(), bytes.size(), name);
  if (header.width > 0 && (header.width != width || header.height != height))
    throw wrong_size(header.width, header.height);
  const DecodedImage mask =
      detail::decode_image(bytes.data(), bytes.size(), name, true, options.max_pixels);
  if (mask.width != width || mask.height != height) throw wrong_size(mask.width, mask.height);
  std::vector<std::uint8_t> fg(n);
  const auto read = [&](auto sample) {
    using T = decltype(sample);
    for (int r = 0; r < height; ++r) {
      const T* row = reinterpret_cast<const T*>(static_cast<const char*>(mask.data) +
                                                static_cast<std::size_t>(r) * mask.row_bytes);
      for (int c = 0; c < width; ++c)
        fg[static_cast<std::size_t>(r) * width + c] =
            row[static_cast<std::ptrdiff_t>(c) * mask.channels] > 0 ? 1 : 0;
    }
  };
  switch (mask.depth) {
    case SampleDepth::U8:
      read(std::uint8_t{});
      break;
    case SampleDepth::U16:
      read(std::uint16_t{});
      break;
    case SampleDepth::F32:
      read(float{});
      break;
    case SampleDepth::F64:
      read(double{});
      break;
  }
  return fg;
}

void require_sample_grid(const PixelSamples& samples, const std::string& name) {
  if (samples.data == nullptr) throw InvalidInputError(name + " has no samples (null data)");
  if (samples.width <= 0 || samples.height <= 0)
    throw InvalidInputError(name + " is " + std::to_string(samples.width) + " x " +
                            std::to_string(samples.height) + " pixels");
}

SampleView checked_sample_view(const PixelSamples& samples, const std::string& name,
                               std::size_t max_pixels) {
  require_sample_grid(samples, name);
  if (exceeds(samples.width, samples.height, max_pixels))
    throw InvalidInputError(too_many_pixels(name, samples.width, samples.height, max_pixels),
                            "max_pixels");
  SampleView view;
  view.data = samples.data;
  view.row_bytes = static_cast<std::size_t>(samples.width) *
                   static_cast<std::size_t>(samples.channels) * sample_bytes(samples.type);
  view.width = samples.width;
  view.height = samples.height;
  view.channels = samples.channels;
  view.type = samples.type;
  view.encoding = samples.float_encoding;
  const std::size_t expected = view.row_bytes * static_cast<std::size_t>(samples.height);
  if (samples.size_bytes != expected)
    throw InvalidInputError(
        name + " has " + std::to_string(samples.size_bytes) + " bytes of samples; " +
        std::to_string(samples.width) + " x " + std::to_string(samples.height) + " x " +
        std::to_string(samples.channels) + " samples take " + std::to_string(expected));
  return view;
}

void check_mask_given_once(const MaskSource& mask) {
  const int ways =
      int{!mask.path.empty()} + int{!mask.file_bytes.empty()} + int{!mask.pixels.empty()};
  if (ways > 1)
    throw InvalidInputError(
        "the mask is given more than one way (a file, file bytes, pixels); give one",
        !mask.pixels.empty() ? "mask_pixels" : "mask_file_bytes");
}

}  // namespace basrelief::detail
