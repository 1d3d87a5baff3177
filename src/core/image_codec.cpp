#include "core/image_codec.h"

#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <new>
#include <ostream>

#include "basrelief/types.h"
#include "core/exr_module.h"
#include "core/modules.h"
#include "core/raster_codecs.h"

namespace basrelief::detail {

namespace {

namespace fs = std::filesystem;

bool starts_with(const std::uint8_t* data, std::size_t size, const char* magic, std::size_t n) {
  return size >= n && std::memcmp(data, magic, n) == 0;
}

std::uint32_t big_endian_u32(const std::uint8_t* b) {
  return (std::uint32_t{b[0]} << 24) | (std::uint32_t{b[1]} << 16) | (std::uint32_t{b[2]} << 8) |
         std::uint32_t{b[3]};
}

// Reads unsigned integers of either byte order, as TIFF stores them.
struct Reader {
  const std::uint8_t* data;
  std::size_t size;
  bool big_endian;
  [[nodiscard]] bool has(std::uint64_t at, std::uint64_t n) const {
    return at <= size && n <= size - at;
  }
  [[nodiscard]] std::uint64_t get(std::uint64_t at, int bytes) const {
    std::uint64_t v = 0;
    for (int k = 0; k < bytes; ++k) {
      const std::uint64_t b = data[at + static_cast<std::uint64_t>(k)];
      v |= big_endian ? b << (8 * (bytes - 1 - k)) : b << (8 * k);
    }
    return v;
  }
};

void read_png_header(const std::uint8_t* data, std::size_t size, const std::string& name,
                     ImageHeader& header) {
  if (size < 33) throw IOError("cannot read " + name + ": truncated PNG");
  header.width = big_endian_u32(data + 16);
  header.height = big_endian_u32(data + 20);
  header.png_colour_type = data[25];
  // Walking the chunks (length, type, data, CRC) up to IEND tells truncation and corruption
  // apart, and in a clearer message than the decoder's.
  std::size_t at = 8;
  while (true) {
    if (size - at < 12) throw IOError("cannot read " + name + ": truncated PNG");
    const std::uint32_t length = big_endian_u32(data + at);
    if (length > size - at - 12) throw IOError("cannot read " + name + ": truncated PNG");
    const uLong crc = crc32(0, data + at + 4, static_cast<uInt>(length + 4));
    if (crc != big_endian_u32(data + at + 8 + length))
      throw IOError("cannot read " + name + ": corrupt PNG (bad checksum)");
    const bool end = std::memcmp(data + at + 4, "IEND", 4) == 0;
    at += 12 + length;
    if (end) break;
  }
}

// The first image's width and length tags (256, 257), classic TIFF or BigTIFF. Missing tags are
// left at 0 for the decoder to refuse. The strips or tiles the directory points to must lie inside
// the bytes: a file cut short is refused as truncated before the decoder sees it.
void read_tiff_header(const std::uint8_t* data, std::size_t size, const std::string& name,
                      ImageHeader& header) {
  const Reader in{data, size, data[0] == 'M'};
  const auto truncated = [&] { return IOError("cannot read " + name + ": truncated TIFF"); };
  if (!in.has(0, 8)) throw truncated();
  const bool big = in.get(2, 2) == 43;
  if (big && !in.has(0, 16)) throw truncated();
  const std::uint64_t ifd = big ? in.get(8, 8) : in.get(4, 4);
  const int count_bytes = big ? 8 : 2, entry_bytes = big ? 20 : 12, value_at = big ? 12 : 8;
  const int field_bytes = big ? 8 : 4;
  if (!in.has(ifd, static_cast<std::uint64_t>(count_bytes))) throw truncated();
  const std::uint64_t entries = in.get(ifd, count_bytes);
  if (entries > size / static_cast<std::uint64_t>(entry_bytes) ||
      !in.has(ifd + static_cast<std::uint64_t>(count_bytes),
              entries * static_cast<std::uint64_t>(entry_bytes)))
    throw truncated();
  // The values of an entry of SHORT (3), LONG (4) or LONG8 (16) integers: inside the entry's
  // value field when they fit, else at the offset it holds.
  const auto values = [&](std::uint64_t at) {
    const std::uint64_t type = in.get(at + 2, 2), count = in.get(at + 4, big ? 8 : 4);
    const int bytes = type == 3 ? 2 : type == 4 ? 4 : type == 16 ? 8 : 0;
    std::vector<std::uint64_t> out;
    if (bytes == 0) return out;
    if (count > size / static_cast<std::uint64_t>(bytes)) throw truncated();
    std::uint64_t from = at + static_cast<std::uint64_t>(value_at);
    if (count * static_cast<std::uint64_t>(bytes) > static_cast<std::uint64_t>(field_bytes))
      from = in.get(from, field_bytes);
    if (!in.has(from, count * static_cast<std::uint64_t>(bytes))) throw truncated();
    out.resize(count);
    for (std::uint64_t k = 0; k < count; ++k)
      out[k] = in.get(from + k * static_cast<std::uint64_t>(bytes), bytes);
    return out;
  };
  std::vector<std::uint64_t> offsets, counts;
  for (std::uint64_t e = 0; e < entries; ++e) {
    const std::uint64_t at =
        ifd + static_cast<std::uint64_t>(count_bytes) + e * static_cast<std::uint64_t>(entry_bytes);
    const std::uint64_t tag = in.get(at, 2);
    if (tag == 256 || tag == 257) {
      const std::vector<std::uint64_t> v = values(at);
      if (!v.empty())
        (tag == 256 ? header.width : header.height) =
            static_cast<std::int64_t>(std::min<std::uint64_t>(v[0], 1ull << 40));
    } else if (tag == 273 || tag == 324) {  // StripOffsets, TileOffsets
      offsets = values(at);
    } else if (tag == 279 || tag == 325) {  // StripByteCounts, TileByteCounts
      counts = values(at);
    }
  }
  for (std::size_t k = 0; k < std::min(offsets.size(), counts.size()); ++k)
    if (!in.has(offsets[k], counts[k])) throw truncated();
}

// The dataWindow attribute of the first header: name\0 type\0 size value ... \0.
void read_exr_header(const std::uint8_t* data, std::size_t size, const std::string& name,
                     ImageHeader& header) {
  const auto truncated = [&] { return IOError("cannot read " + name + ": truncated OpenEXR"); };
  std::size_t at = 8;
  auto read_string = [&]() -> std::string {
    const auto* end = static_cast<const std::uint8_t*>(std::memchr(data + at, 0, size - at));
    if (!end) throw truncated();
    std::string s(reinterpret_cast<const char*>(data + at),
                  static_cast<std::size_t>(end - data - at));
    at += s.size() + 1;
    return s;
  };
  while (true) {
    if (at >= size) throw truncated();
    const std::string attribute = read_string();
    if (attribute.empty())
      throw IOError("cannot read " + name + ": corrupt OpenEXR (no data window)");
    const std::string type = read_string();
    if (size - at < 4) throw truncated();
    const Reader in{data, size, false};
    const std::uint64_t length = in.get(at, 4);
    at += 4;
    if (length > size - at) throw truncated();
    if (attribute == "dataWindow" && type == "box2i" && length == 16) {
      auto i32 = [&](std::size_t k) {
        return static_cast<std::int64_t>(static_cast<std::int32_t>(in.get(at + 4 * k, 4)));
      };
      header.width = i32(2) - i32(0) + 1;
      header.height = i32(3) - i32(1) + 1;
      if (header.width <= 0 || header.height <= 0)
        throw IOError("cannot read " + name + ": corrupt OpenEXR (empty data window)");
      return;
    }
    at += length;
  }
}

// One channel holding the largest colour sample of each pixel (alpha left out).
template <class T>
void reduce_to_grey(const DecodedImage& in, T* out) {
  const int colours = in.channels >= 3 ? 3 : 1;
  for (int r = 0; r < in.height; ++r) {
    const T* row = reinterpret_cast<const T*>(static_cast<const std::uint8_t*>(in.data) +
                                              static_cast<std::size_t>(r) * in.row_bytes);
    for (int c = 0; c < in.width; ++c) {
      const T* p = row + static_cast<std::ptrdiff_t>(c) * in.channels;
      T v = p[0];
      for (int k = 1; k < colours; ++k) v = std::max(v, p[k]);
      out[static_cast<std::size_t>(r) * in.width + c] = v;
    }
  }
}

DecodedImage to_grey(const DecodedImage& in) {
  if (in.channels == 1) return in;
  const std::size_t sample = sample_size(in.depth);
  const std::size_t row_bytes = static_cast<std::size_t>(in.width) * sample;
  auto pixels =
      std::make_shared<std::vector<std::uint8_t>>(row_bytes * static_cast<std::size_t>(in.height));
  switch (in.depth) {
    case SampleDepth::U8:
      reduce_to_grey(in, pixels->data());
      break;
    case SampleDepth::U16:
      reduce_to_grey(in, reinterpret_cast<std::uint16_t*>(pixels->data()));
      break;
    case SampleDepth::F32:
      reduce_to_grey(in, reinterpret_cast<float*>(pixels->data()));
      break;
    case SampleDepth::F64:
      reduce_to_grey(in, reinterpret_cast<double*>(pixels->data()));
      break;
  }
  DecodedImage out;
  static_cast<ImageSamples&>(out) = in;
  out.channels = 1;
  out.data = pixels->data();
  out.row_bytes = row_bytes;
  out.owner = pixels;
  return out;
}

}  // namespace

ImageHeader read_image_header(const std::uint8_t* data, std::size_t size, const std::string& name) {
  ImageHeader header;
  if (starts_with(data, size, "\x89PNG\r\n\x1a\n", 8)) {
    header.format = FileFormat::Png;
    read_png_header(data, size, name, header);
  } else if (starts_with(data, size, "II*\0", 4) || starts_with(data, size, "MM\0*", 4) ||
             starts_with(data, size, "II+\0", 4) || starts_with(data, size, "MM\0+", 4)) {
    header.format = FileFormat::Tiff;
    read_tiff_header(data, size, name, header);
  } else if (starts_with(data, size, "\x76\x2f\x31\x01", 4)) {
    header.format = FileFormat::Exr;
    read_exr_header(data, size, name, header);
  }
  return header;
}

DecodedImage decode_image(const std::uint8_t* data, std::size_t size, const std::string& name,
                          bool grey, std::uint64_t max_pixels) {
  if (starts_with(data, size, "\x76\x2f\x31\x01", 4))
    return exr_codec("read " + name).decode(data, size, name, grey, max_pixels);
  DecodedImage image;
  if (starts_with(data, size, "\x89PNG\r\n\x1a\n", 8))
    image = decode_png(data, size, name, max_pixels);
  else if (starts_with(data, size, "II*\0", 4) || starts_with(data, size, "MM\0*", 4) ||
           starts_with(data, size, "II+\0", 4) || starts_with(data, size, "MM\0+", 4))
    image = decode_tiff(data, size, name, max_pixels);
  else
    throw IOError("cannot read " + name + ": not a PNG, TIFF or OpenEXR image");
  return grey ? to_grey(image) : image;
}

std::vector<std::uint8_t> encode_image(FileFormat format, const ImageSamples& image,
                                       const std::string& what) {
  if (image.width < 1 || image.height < 1 || image.channels < 1 || image.channels > 4 ||
      image.data == nullptr ||
      image.row_bytes < static_cast<std::size_t>(image.width) *
                            static_cast<std::size_t>(image.channels) * sample_size(image.depth))
    throw IOError("cannot encode " + what + ": not an image of 1 to 4 channels");
  switch (format) {
    case FileFormat::Png:
      return encode_png(image, what);
    case FileFormat::Tiff:
      return encode_tiff(image, what);
    case FileFormat::Exr:
    case FileFormat::Other:
      break;
  }
  throw IOError("cannot encode " + what + ": PNG and TIFF only");
}

void write_image(std::ostream& out, FileFormat format, const ImageSamples& image,
                 const std::string& what) {
  const std::vector<std::uint8_t> bytes = encode_image(format, image, what);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
  if (!out) throw IOError("cannot write " + what + ": the stream failed");
}

void check_image_size(std::int64_t width, std::int64_t height, std::uint64_t max_pixels,
                      const std::string& name) {
  if (width < 1 || height < 1 || width > INT32_MAX || height > INT32_MAX)
    throw IOError("cannot read " + name + ": corrupt image size (" + std::to_string(width) + " x " +
                  std::to_string(height) + ")");
  if (static_cast<std::uint64_t>(width) * static_cast<std::uint64_t>(height) > max_pixels)
    throw InvalidInputError(name + " is " + std::to_string(width) + " x " + std::to_string(height) +
                                " pixels, more than the limit of " + std::to_string(max_pixels),
                            "max_pixels");
}

std::size_t image_bytes(std::size_t row_bytes, std::int64_t height) {
  if (height > 0 &&
      row_bytes > std::numeric_limits<std::size_t>::max() / 2 / static_cast<std::size_t>(height))
    throw std::bad_alloc();
  return row_bytes * static_cast<std::size_t>(height);
}

std::size_t sample_size(SampleDepth depth) {
  switch (depth) {
    case SampleDepth::U8:
      return 1;
    case SampleDepth::U16:
      return 2;
    case SampleDepth::F32:
      return 4;
    case SampleDepth::F64:
      break;
  }
  return 8;
}

namespace {

// An exception's message on one line (libpng's and libtiff's may span several).
std::string one_line(const char* what) {
  std::string s(what);
  std::replace(s.begin(), s.end(), '\n', ' ');
  return s;
}

}  // namespace

std::string tidy_message(const char* message) {
  std::string s = one_line(message);
  while (!s.empty() && (s.back() == '.' || s.back() == ' ')) s.pop_back();
  return s.empty() ? "unreadable data" : s;
}

const ExrCodec& exr_codec(const std::string& purpose) {
  // A failed load throws and is tried again by the next call (the static stays unset).
  static const ExrCodec& codec = *reinterpret_cast<decltype(&basrelief_exr_codec_v1)>(
      module_entry(BASRELIEF_EXR_MODULE, "basrelief_exr_codec_v1", purpose, "OpenEXR"))();
  return codec;
}

void write_exr(std::ostream& out, int width, int height, const std::vector<std::string>& names,
               const std::vector<float>& interleaved, const std::string& what) {
  exr_codec("write " + what).write(out, width, height, names, interleaved, what);
}

std::vector<std::uint8_t> read_file_bytes(const std::string& path, const std::string& name) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw IOError("cannot read " + name + ": no such file");
  if (!fs::is_regular_file(path, ec)) throw IOError("cannot read " + name + ": not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IOError("cannot read " + name + ": permission denied");
  // One read of the whole file: an istreambuf_iterator copy went a byte at a time (13 M
  // instructions for a 2 MB PNG) and grew the vector as it went.
  const std::uintmax_t size = fs::file_size(path, ec);
  if (ec) throw IOError("cannot read " + name + ": " + ec.message());
  if (size == 0) throw IOError("cannot read " + name + ": the file is empty");
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(size));
  in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size));
  if (in.gcount() != static_cast<std::streamsize>(size))
    throw IOError("cannot read " + name + ": the file changed while it was read");
  return bytes;
}

}  // namespace basrelief::detail
