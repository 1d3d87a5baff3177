// PNG through libpng. libpng reports errors through a function that must not return, and prints
// errors and warnings on stderr unless given functions of its own: ours copy the message into the
// call's context and longjmp back to the setjmp in png_guarded, which is the only place libpng is
// called from. No C++ object with a destructor lives in the frames a longjmp skips (libpng's, the
// read and write callbacks, the lambdas png_guarded runs), so the jump is as safe as in C.
#include <png.h>
#include <zlib.h>

#include <bit>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <new>

#include "basrelief/types.h"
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

}  // namespace

DecodedImage decode_png(const std::uint8_t* data, std::size_t size, const std::string& name,
                        std::uint64_t max_pixels) {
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
