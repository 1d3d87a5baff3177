// PNG through libpng. libpng reports errors through a function that must not return, and prints
// errors and warnings on stderr unless given functions of its own: ours copy the message into the
// call's context and longjmp back to the setjmp in png_guarded, which is the only place libpng is
// called from. No C++ object with a destructor lives in the frames a longjmp skips (libpng's, the
// read and write callbacks, the lambdas png_guarded runs), so the jump is as safe as in C.
#include <libdeflate.h>
#include <png.h>
#include <zlib.h>

#include <algorithm>
#include <bit>
#include <csetjmp>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <new>
#include <optional>

#include "basrelief/types.h"
#include "core/first_touch.h"
#include "core/raster_codecs.h"

namespace basrelief::detail {

namespace {

struct PngContext {
  // Reading: the file's bytes.
  const std::uint8_t* data = nullptr;
  std::size_t size = 0, at = 0;
  // Writing: the encoded bytes so far.
  std::vector<std::uint8_t>* out = nullptr;
  bool out_of_memory = false;
  char message[256] = {};
};

PngContext& context_of(png_structp png) {
  return *static_cast<PngContext*>(png_get_error_ptr(png));
}

[[noreturn]] void on_error(png_structp png, png_const_charp message) {
  PngContext& context = context_of(png);
  std::snprintf(context.message, sizeof context.message, "%s", message ? message : "");
  png_longjmp(png, 1);
}

void on_warning(png_structp, png_const_charp) {}

void read_bytes(png_structp png, png_bytep out, png_size_t n) {
  PngContext& context = *static_cast<PngContext*>(png_get_io_ptr(png));
  if (n > context.size - context.at) png_error(png, "the file ends early");
  std::memcpy(out, context.data + context.at, n);
  context.at += n;
}

void write_bytes(png_structp png, png_bytep bytes, png_size_t n) {
  PngContext& context = *static_cast<PngContext*>(png_get_io_ptr(png));
  try {
    context.out->insert(context.out->end(), bytes, bytes + n);
  } catch (const std::bad_alloc&) {
    context.out_of_memory = true;
  }
  // Outside the try block: the jump leaves no handler or object behind.
  if (context.out_of_memory) png_error(png, "out of memory");
}

void flush_bytes(png_structp) {}

// Runs f, which calls libpng only; false when libpng reported an error (the message is in the
// context).
template <class F>
bool png_guarded(png_structp png, F&& f) {
  if (setjmp(png_jmpbuf(png))) return false;
  f();
  return true;
}

// Frees libpng's structures on every way out.
struct ReadStructs {
  png_structp png = nullptr;
  png_infop info = nullptr;
  ~ReadStructs() { png_destroy_read_struct(&png, info ? &info : nullptr, nullptr); }
};

struct WriteStructs {
  png_structp png = nullptr;
  png_infop info = nullptr;
  ~WriteStructs() { png_destroy_write_struct(&png, info ? &info : nullptr); }
};

constexpr bool kLittleEndian = std::endian::native == std::endian::little;

std::uint32_t big_endian(const std::uint8_t* p) {
  return std::uint32_t{p[0]} << 24 | std::uint32_t{p[1]} << 16 | std::uint32_t{p[2]} << 8 | p[3];
}

int paeth(int a, int b, int c) {
  const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  return pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
}

struct Decompressor {
  libdeflate_decompressor* d = libdeflate_alloc_decompressor();
  ~Decompressor() { libdeflate_free_decompressor(d); }
};

}  // namespace

// The samples of the common PNG without libpng: one that is not interlaced, of 8 or 16 bits,
// grey, grey and alpha, RGB or RGBA, with no palette and no transparency chunk, every chunk's
// CRC right and nothing unusual in its chunks; libdeflate inflates it whole (1.5 ms for a 1024
// px 16-bit depth image where zlib took 4.9, and the whole decode 7.3). Anything else, or any
// doubt, is nullopt: libpng then decodes it, or says what is wrong with it, as before. The
// samples are those libpng gives (as png_set_swap leaves 16-bit ones: native byte order).
std::optional<DecodedImage> decode_common_png(const std::uint8_t* data, std::size_t size,
                                              const std::string& name, std::uint64_t max_pixels) {
  static constexpr std::uint8_t kSignature[8] = {137, 80, 78, 71, 13, 10, 26, 10};
  if (size < 8 + 25 || std::memcmp(data, kSignature, 8) != 0) return std::nullopt;
  std::int64_t width = 0, height = 0;
  int bits = 0, channels = 0;
  std::vector<std::uint8_t> compressed;
  const std::uint8_t* only_idat = nullptr;  // the common case: one IDAT, inflated in place
  std::size_t only_idat_size = 0;
  int idats = 0;
  bool idat_ended = false, ended = false;
  for (std::size_t at = 8; !ended;) {
    if (size - at < 12) return std::nullopt;
    const std::uint32_t length = big_endian(data + at);
    if (length > 0x7fffffffu || size - at - 12 < length) return std::nullopt;
    const std::uint8_t* type = data + at + 4;
    const std::uint8_t* body = type + 4;
    if (libdeflate_crc32(0, type, length + 4) != big_endian(body + length)) return std::nullopt;
    const auto is = [&](const char* t) { return std::memcmp(type, t, 4) == 0; };
    if (at == 8) {  // IHDR first
      if (!is("IHDR") || length != 13) return std::nullopt;
      width = big_endian(body);
      height = big_endian(body + 4);
      bits = body[8];
      const int colour = body[9];
      channels = colour == 0 ? 1 : colour == 4 ? 2 : colour == 2 ? 3 : colour == 6 ? 4 : 0;
      if (width == 0 || height == 0 || width > 0x7fffffff || height > 0x7fffffff ||
          (bits != 8 && bits != 16) || channels == 0 || body[10] != 0 || body[11] != 0 ||
          body[12] != 0)
        return std::nullopt;
    } else if (is("IDAT")) {
      if (idat_ended) return std::nullopt;
      if (idats++ == 0) {
        only_idat = body;
        only_idat_size = length;
      } else {
        if (idats == 2) compressed.assign(only_idat, only_idat + only_idat_size);
        compressed.insert(compressed.end(), body, body + length);
      }
    } else if (is("IEND")) {
      ended = true;
    } else {
      // tRNS becomes alpha and a palette is expanded (libpng's work); an unknown critical chunk
      // is libpng's error to give. Other ancillary chunks do not change the samples.
      if (is("tRNS") || is("PLTE") || !(type[0] & 0x20)) return std::nullopt;
      if (idats > 0) idat_ended = true;
    }
    at += 12 + length;
  }
  if (idats == 0) return std::nullopt;
  check_image_size(width, height, max_pixels, name);
  const std::size_t bytes_per_pixel = static_cast<std::size_t>(channels * bits / 8);
  const std::size_t row_bytes = static_cast<std::size_t>(width) * bytes_per_pixel;
  const std::size_t filtered = image_bytes(row_bytes + 1, height);
  // libdeflate writes every byte, from one thread: the pages are touched on all threads first.
  const std::shared_ptr<std::uint8_t[]> pixels =
      std::make_shared_for_overwrite<std::uint8_t[]>(filtered);
  touch_pages(pixels.get(), filtered);
  const std::uint8_t* in = idats == 1 ? only_idat : compressed.data();
  const std::size_t in_size = idats == 1 ? only_idat_size : compressed.size();
  Decompressor inflater;
  if (!inflater.d) throw std::bad_alloc();
  std::size_t used = 0, produced = 0;
  if (libdeflate_zlib_decompress_ex(inflater.d, in, in_size, pixels.get(), filtered, &used,
                                    &produced) != LIBDEFLATE_SUCCESS ||
      used != in_size || produced != filtered)
    return std::nullopt;
  // Unfiltered in place: row r's samples move forward over its filter byte and the rows before.
  std::uint8_t* out = pixels.get();
  const std::size_t bpp = bytes_per_pixel;
  for (std::int64_t r = 0; r < height; ++r) {
    const std::uint8_t* src = pixels.get() + static_cast<std::size_t>(r) * (row_bytes + 1);
    const int filter = src[0];
    ++src;
    std::uint8_t* row = out + static_cast<std::size_t>(r) * row_bytes;
    const std::uint8_t* up = r > 0 ? row - row_bytes : nullptr;
    // The first pixel has no left neighbour; after it no lane tests for one (a branch a byte
    // cost more than the filter).
    const std::size_t first = std::min(bpp, row_bytes);
    switch (filter) {
      case 0:
        std::memmove(row, src, row_bytes);
        break;
      case 1:
        std::memmove(row, src, first);
        for (std::size_t i = first; i < row_bytes; ++i)
          row[i] = static_cast<std::uint8_t>(src[i] + row[i - bpp]);
        break;
      case 2:
        if (!up)
          std::memmove(row, src, row_bytes);
        else
          for (std::size_t i = 0; i < row_bytes; ++i)
            row[i] = static_cast<std::uint8_t>(src[i] + up[i]);
        break;
      case 3:
        for (std::size_t i = 0; i < first; ++i)
          row[i] = static_cast<std::uint8_t>(src[i] + ((up ? up[i] : 0) >> 1));
        for (std::size_t i = first; i < row_bytes; ++i)
          row[i] = static_cast<std::uint8_t>(src[i] + ((row[i - bpp] + (up ? up[i] : 0)) >> 1));
        break;
      case 4:
        for (std::size_t i = 0; i < first; ++i)
          row[i] = static_cast<std::uint8_t>(src[i] + (up ? up[i] : 0));  // Paeth(0, b, 0) = b
        for (std::size_t i = first; i < row_bytes; ++i) {
          const int a = row[i - bpp], b = up ? up[i] : 0, c = up ? up[i - bpp] : 0;
          row[i] = static_cast<std::uint8_t>(src[i] + paeth(a, b, c));
        }
        break;
      default:
        return std::nullopt;  // libpng's "bad adaptive filter value"
    }
  }
  if (bits == 16 && kLittleEndian) {  // PNG stores big-endian
    const auto samples = static_cast<std::ptrdiff_t>(image_bytes(row_bytes, height) / 2);
#pragma omp parallel for schedule(static) if (samples >= (std::ptrdiff_t{1} << 20))
    for (std::ptrdiff_t i = 0; i < samples; ++i) {
      std::uint16_t v;
      std::memcpy(&v, out + 2 * i, 2);
      v = static_cast<std::uint16_t>(v << 8 | v >> 8);
      std::memcpy(out + 2 * i, &v, 2);
    }
  }
  DecodedImage image;
  image.width = static_cast<int>(width);
  image.height = static_cast<int>(height);
  image.channels = channels;
  image.depth = bits == 16 ? SampleDepth::U16 : SampleDepth::U8;
  image.data = pixels.get();
  image.row_bytes = row_bytes;
  image.owner = pixels;
  return image;
}

DecodedImage decode_png(const std::uint8_t* data, std::size_t size, const std::string& name,
                        std::uint64_t max_pixels) {
  if (std::optional<DecodedImage> common = decode_common_png(data, size, name, max_pixels))
    return *std::move(common);
  PngContext context;
  context.data = data;
  context.size = size;
  ReadStructs s;
  s.png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &context, on_error, on_warning);
  if (!s.png) throw std::bad_alloc();
  s.info = png_create_info_struct(s.png);
  if (!s.info) throw std::bad_alloc();
  const auto damaged = [&] {
    return IOError("cannot read " + name + ": damaged PNG (" + tidy_message(context.message) + ")");
  };

  if (!png_guarded(s.png, [&] {
        png_set_read_fn(s.png, &context, read_bytes);
        // Sizes are checked below against max_pixels instead of libpng's own limits.
        png_set_user_limits(s.png, 0x7fffffff, 0x7fffffff);
        png_read_info(s.png, s.info);
      }))
    throw damaged();
  const std::int64_t width = png_get_image_width(s.png, s.info);
  const std::int64_t height = png_get_image_height(s.png, s.info);
  check_image_size(width, height, max_pixels, name);
  const int colour_type = png_get_color_type(s.png, s.info);
  const int bit_depth = png_get_bit_depth(s.png, s.info);

  if (!png_guarded(s.png, [&] {
        if (colour_type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(s.png);
        if (colour_type == PNG_COLOR_TYPE_GRAY && bit_depth < 8)
          png_set_expand_gray_1_2_4_to_8(s.png);
        if (png_get_valid(s.png, s.info, PNG_INFO_tRNS)) png_set_tRNS_to_alpha(s.png);
        if (bit_depth == 16 && kLittleEndian) png_set_swap(s.png);  // PNG stores big-endian
        png_set_interlace_handling(s.png);
        png_read_update_info(s.png, s.info);
      }))
    throw damaged();
  const int channels = png_get_channels(s.png, s.info);
  const int depth = png_get_bit_depth(s.png, s.info);
  const std::size_t row_bytes = png_get_rowbytes(s.png, s.info);
  if ((depth != 8 && depth != 16) || channels < 1 || channels > 4 ||
      row_bytes != static_cast<std::size_t>(width) * static_cast<std::size_t>(channels) *
                       static_cast<std::size_t>(depth / 8))
    throw IOError("cannot read " + name + ": unexpected PNG layout");

  auto pixels = std::make_shared<std::vector<std::uint8_t>>(image_bytes(row_bytes, height));
  std::vector<png_bytep> rows(static_cast<std::size_t>(height));
  for (std::size_t r = 0; r < rows.size(); ++r) rows[r] = pixels->data() + r * row_bytes;
  if (!png_guarded(s.png, [&] {
        png_read_image(s.png, rows.data());
        png_read_end(s.png, nullptr);
      }))
    throw damaged();

  DecodedImage out;
  out.width = static_cast<int>(width);
  out.height = static_cast<int>(height);
  out.channels = channels;
  out.depth = depth == 16 ? SampleDepth::U16 : SampleDepth::U8;
  out.data = pixels->data();
  out.row_bytes = row_bytes;
  out.owner = pixels;
  return out;
}

std::vector<std::uint8_t> encode_png(const ImageSamples& image, const std::string& what) {
  if (image.depth != SampleDepth::U8 && image.depth != SampleDepth::U16)
    throw IOError("cannot encode " + what + " as PNG: samples must be 8 or 16-bit");
  static constexpr int kColourTypes[] = {PNG_COLOR_TYPE_GRAY, PNG_COLOR_TYPE_GRAY_ALPHA,
                                         PNG_COLOR_TYPE_RGB, PNG_COLOR_TYPE_RGB_ALPHA};
  const int bits = image.depth == SampleDepth::U16 ? 16 : 8;
  std::vector<std::uint8_t> bytes;
  PngContext context;
  context.out = &bytes;
  WriteStructs s;
  s.png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &context, on_error, on_warning);
  if (!s.png) throw std::bad_alloc();
  s.info = png_create_info_struct(s.png);
  if (!s.info) throw std::bad_alloc();
  // Outside the guarded call: a longjmp out of it must not skip a destructor.
  std::vector<png_text> chunks(image.text.size());
  for (std::size_t k = 0; k < image.text.size(); ++k) {
    chunks[k].compression = PNG_TEXT_COMPRESSION_NONE;
    chunks[k].key = const_cast<png_charp>(image.text[k].first.c_str());
    chunks[k].text = const_cast<png_charp>(image.text[k].second.c_str());
    chunks[k].text_length = image.text[k].second.size();
  }
  const bool written = png_guarded(s.png, [&] {
    png_set_write_fn(s.png, &context, write_bytes, flush_bytes);
    png_set_IHDR(s.png, s.info, static_cast<png_uint_32>(image.width),
                 static_cast<png_uint_32>(image.height), bits, kColourTypes[image.channels - 1],
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    // Tuned for speed as OpenCV was (the sub filter, zlib's fastest level, run-length matches):
    // zlib's default level took a relief with a 1024 x 1024 triangulation picture from 0.12 to
    // 0.38 s of writing, for files a third smaller.
    png_set_filter(s.png, PNG_FILTER_TYPE_BASE, PNG_FILTER_SUB);
    png_set_compression_level(s.png, Z_BEST_SPEED);
    png_set_compression_strategy(s.png, Z_RLE);
    if (!chunks.empty())
      png_set_text(s.png, s.info, chunks.data(), static_cast<int>(chunks.size()));
    png_write_info(s.png, s.info);
    if (bits == 16 && kLittleEndian) png_set_swap(s.png);
    const auto* base = static_cast<const std::uint8_t*>(image.data);
    // libpng copies each row before filtering it, so the caller's samples are only read.
    for (int r = 0; r < image.height; ++r)
      png_write_row(s.png,
                    const_cast<png_bytep>(base + static_cast<std::size_t>(r) * image.row_bytes));
    png_write_end(s.png, nullptr);
  });
  if (context.out_of_memory) throw std::bad_alloc();
  if (!written)
    throw IOError("cannot encode " + what + " as PNG (" + tidy_message(context.message) + ")");
  return bytes;
}

}  // namespace basrelief::detail
