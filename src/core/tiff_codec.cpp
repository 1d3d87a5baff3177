// TIFF through libtiff, over bytes in memory (TIFFClientOpenExt). libtiff prints its errors and
// warnings on stderr through process-wide handlers unless a handle has its own: each call here
// passes handlers of its own in TIFFOpenOptions (libtiff 4.5), which keep the first error for the
// exception and drop warnings. Nothing global is set.
#include <tiffio.h>

#include <algorithm>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <limits>
#include <new>

#include "basrelief/types.h"
#include "core/raster_codecs.h"

namespace basrelief::detail {

namespace {

struct TiffLog {
  bool failed = false;
  char message[256] = {};
};

int on_error(TIFF*, void* user, const char*, const char* format, va_list args) {
  auto& log = *static_cast<TiffLog*>(user);
  if (!log.failed) std::vsnprintf(log.message, sizeof log.message, format, args);
  log.failed = true;
  return 1;  // handled: libtiff calls no other handler
}

int on_warning(TIFF*, void*, const char*, const char*, va_list) { return 1; }

// The bytes libtiff reads, or writes (growing as it writes; it seeks back to patch offsets).
struct MemoryFile {
  const std::uint8_t* data = nullptr;
  std::vector<std::uint8_t>* out = nullptr;
  std::uint64_t size = 0, at = 0;
  bool out_of_memory = false;
};

MemoryFile& file_of(thandle_t handle) { return *static_cast<MemoryFile*>(handle); }

tmsize_t read_proc(thandle_t handle, void* buffer, tmsize_t n) {
  MemoryFile& f = file_of(handle);
  if (n <= 0 || f.at >= f.size) return 0;
  const std::uint64_t count = std::min<std::uint64_t>(static_cast<std::uint64_t>(n), f.size - f.at);
  const std::uint8_t* from = f.out ? f.out->data() : f.data;
  std::memcpy(buffer, from + f.at, count);
  f.at += count;
  return static_cast<tmsize_t>(count);
}

tmsize_t write_proc(thandle_t handle, void* buffer, tmsize_t n) {
  MemoryFile& f = file_of(handle);
  if (!f.out || n < 0) return 0;
  const std::uint64_t end = f.at + static_cast<std::uint64_t>(n);
  try {
    if (end > f.out->size()) f.out->resize(end);
  } catch (const std::bad_alloc&) {
    f.out_of_memory = true;
    return 0;  // a short write: libtiff reports an error
  }
  std::memcpy(f.out->data() + f.at, buffer, static_cast<std::size_t>(n));
  f.at = end;
  f.size = std::max(f.size, end);
  return n;
}

toff_t seek_proc(thandle_t handle, toff_t offset, int whence) {
  MemoryFile& f = file_of(handle);
  std::uint64_t base = 0;
  if (whence == SEEK_CUR) base = f.at;
  if (whence == SEEK_END) base = f.size;
  if (offset > std::numeric_limits<std::uint64_t>::max() / 2 - base) return static_cast<toff_t>(-1);
  f.at = base + offset;
  return f.at;
}

int close_proc(thandle_t) { return 0; }
toff_t size_proc(thandle_t handle) { return file_of(handle).size; }
int map_proc(thandle_t, void**, toff_t*) { return 0; }  // not mapped: libtiff reads
void unmap_proc(thandle_t, void*, toff_t) {}

// Opens `file` with handlers that write to `log`; null on failure (the reason in the log).
TIFF* open_tiff(MemoryFile& file, TiffLog& log, const char* mode, tmsize_t max_alloc) {
  TIFFOpenOptions* options = TIFFOpenOptionsAlloc();
  if (!options) throw std::bad_alloc();
  TIFFOpenOptionsSetErrorHandlerExtR(options, on_error, &log);
  TIFFOpenOptionsSetWarningHandlerExtR(options, on_warning, &log);
  TIFFOpenOptionsSetMaxSingleMemAlloc(options, max_alloc);
  TIFF* tif = TIFFClientOpenExt("image", mode, &file, read_proc, write_proc, seek_proc, close_proc,
                                size_proc, map_proc, unmap_proc, options);
  TIFFOpenOptionsFree(options);
  return tif;
}

struct Closer {
  TIFF* tif;
  ~Closer() { TIFFClose(tif); }
};

// Not a normal layout for an image to read: refused rather than guessed at.
constexpr std::uint64_t kMaxTilePixels = 1u << 20;

}  // namespace

DecodedImage decode_tiff(const std::uint8_t* data, std::size_t size, const std::string& name,
                         std::uint64_t max_pixels) {
  // libtiff's own buffers hold at most the compressed bytes of a strip or tile, or directory
  // arrays, all within the file; a claim far beyond its size is damage.
  const tmsize_t max_alloc = static_cast<tmsize_t>(
      std::min<std::uint64_t>(std::max<std::uint64_t>(256u << 20, 4 * std::uint64_t{size}),
                              std::numeric_limits<tmsize_t>::max()));
  TiffLog log;
  MemoryFile file;
  file.data = data;
  file.size = size;
  // "m": not mapped; libtiff reads through read_proc and never writes to the caller's bytes.
  TIFF* tif = open_tiff(file, log, "rm", max_alloc);
  const auto damaged = [&](const char* what) {
    return IOError("cannot read " + name + ": damaged TIFF (" +
                   tidy_message(log.failed ? log.message : what) + ")");
  };
  if (!tif) throw damaged("not a readable TIFF");
  const Closer closer{tif};

  std::uint32_t width = 0, height = 0;
  if (!TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &width) ||
      !TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &height))
    throw damaged("no image width or length");
  check_image_size(width, height, max_pixels, name);
  std::uint16_t spp = 1, bits = 1, format = SAMPLEFORMAT_UINT, planar = PLANARCONFIG_CONTIG;
  std::uint16_t photometric = 0, compression = COMPRESSION_NONE;
  TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLESPERPIXEL, &spp);
  TIFFGetFieldDefaulted(tif, TIFFTAG_BITSPERSAMPLE, &bits);
  TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLEFORMAT, &format);
  TIFFGetFieldDefaulted(tif, TIFFTAG_PLANARCONFIG, &planar);
  TIFFGetFieldDefaulted(tif, TIFFTAG_COMPRESSION, &compression);
  if (!TIFFGetField(tif, TIFFTAG_PHOTOMETRIC, &photometric))
    photometric = spp >= 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK;

  const auto refuse = [&](const std::string& why) {
    return InvalidInputError(name + " is a TIFF of " + why +
                             "; basrelief reads grey or RGB TIFF (with or without alpha) of "
                             "8/16-bit unsigned or 32/64-bit float samples");
  };
  SampleDepth depth;
  if (format == SAMPLEFORMAT_UINT && bits == 8)
    depth = SampleDepth::U8;
  else if (format == SAMPLEFORMAT_UINT && bits == 16)
    depth = SampleDepth::U16;
  else if (format == SAMPLEFORMAT_IEEEFP && bits == 32)
    depth = SampleDepth::F32;
  else if (format == SAMPLEFORMAT_IEEEFP && bits == 64)
    depth = SampleDepth::F64;
  else
    throw refuse(std::to_string(bits) + "-bit " +
                 (format == SAMPLEFORMAT_INT      ? "signed integer"
                  : format == SAMPLEFORMAT_IEEEFP ? "float"
                  : format == SAMPLEFORMAT_UINT   ? "unsigned integer"
                                                  : "complex or unknown") +
                 " samples");
  const bool grey_ok = photometric == PHOTOMETRIC_MINISBLACK && spp <= 2;
  const bool rgb_ok = photometric == PHOTOMETRIC_RGB && (spp == 3 || spp == 4);
  if (!grey_ok && !rgb_ok) {
    const char* kind = photometric == PHOTOMETRIC_MINISWHITE  ? "white-is-zero grey"
                       : photometric == PHOTOMETRIC_PALETTE   ? "palette colour"
                       : photometric == PHOTOMETRIC_YCBCR     ? "YCbCr colour"
                       : photometric == PHOTOMETRIC_SEPARATED ? "CMYK colour"
                       : (photometric == PHOTOMETRIC_MINISBLACK || photometric == PHOTOMETRIC_RGB)
                           ? "grey or RGB"
                           : "an unusual photometric interpretation";
    throw refuse(std::string(kind) + " with " + std::to_string(spp) +
                 (spp == 1 ? " sample" : " samples") + " per pixel");
  }
  if (planar != PLANARCONFIG_CONTIG && planar != PLANARCONFIG_SEPARATE)
    throw damaged("unknown planar configuration");
  if (!TIFFIsCODECConfigured(compression))
    throw refuse("compression " + std::to_string(compression) +
                 ", which libtiff here cannot decode");

  const std::size_t sample = sample_size(depth);
  const std::size_t row_bytes = std::size_t{width} * spp * sample;
  const bool planes = planar == PLANARCONFIG_SEPARATE && spp > 1;
  // Samples of a pixel in one strip or tile: all of them, or one when each plane is apart.
  const std::size_t per_chunk = planes ? 1 : spp;
  const std::size_t plane_count = planes ? spp : 1;
  auto pixels = std::make_shared<std::vector<std::uint8_t>>(image_bytes(row_bytes, height));
  std::uint8_t* out = pixels->data();
  // Copies a chunk of cw x ch pixels (per_chunk samples each) to (x0, y0), channel c0, clipped.
  const auto place = [&](const std::uint8_t* chunk, std::uint32_t cw, std::uint32_t ch,
                         std::uint32_t x0, std::uint32_t y0, std::size_t c0) {
    const std::uint32_t rows = std::min(ch, height - y0), cols = std::min(cw, width - x0);
    const std::size_t pixel = per_chunk * sample;
    for (std::uint32_t r = 0; r < rows; ++r) {
      const std::uint8_t* from = chunk + std::size_t{r} * cw * pixel;
      std::uint8_t* to =
          out + (std::size_t{y0} + r) * row_bytes + (std::size_t{x0} * spp + c0) * sample;
      if (!planes) {
        std::memcpy(to, from, std::size_t{cols} * pixel);
        continue;
      }
      for (std::uint32_t c = 0; c < cols; ++c)
        std::memcpy(to + std::size_t{c} * spp * sample, from + std::size_t{c} * sample, sample);
    }
  };

  if (TIFFIsTiled(tif)) {
    std::uint32_t tw = 0, th = 0;
    if (!TIFFGetField(tif, TIFFTAG_TILEWIDTH, &tw) || !TIFFGetField(tif, TIFFTAG_TILELENGTH, &th) ||
        tw == 0 || th == 0)
      throw damaged("no tile size");
    if (std::uint64_t{tw} * th >
        std::max<std::uint64_t>(kMaxTilePixels, std::uint64_t{width} * height))
      throw refuse("tiles of " + std::to_string(tw) + " x " + std::to_string(th) + " pixels");
    const std::size_t tile_bytes = std::size_t{tw} * th * per_chunk * sample;
    if (static_cast<std::uint64_t>(TIFFTileSize64(tif)) != tile_bytes)
      throw damaged("unexpected tile size");
    std::vector<std::uint8_t> tile(tile_bytes);
    for (std::size_t p = 0; p < plane_count; ++p)
      for (std::uint64_t y = 0; y < height; y += th)
        for (std::uint64_t x = 0; x < width; x += tw) {
          const auto x0 = static_cast<std::uint32_t>(x), y0 = static_cast<std::uint32_t>(y);
          const std::uint32_t index =
              TIFFComputeTile(tif, x0, y0, 0, static_cast<std::uint16_t>(p));
          if (TIFFReadEncodedTile(tif, index, tile.data(), static_cast<tmsize_t>(tile_bytes)) !=
              static_cast<tmsize_t>(tile_bytes))
            throw damaged("a tile does not decode");
          place(tile.data(), tw, th, x0, y0, p);
        }
  } else {
    std::uint32_t rows_per_strip = height;
    TIFFGetFieldDefaulted(tif, TIFFTAG_ROWSPERSTRIP, &rows_per_strip);
    rows_per_strip = std::clamp<std::uint32_t>(rows_per_strip, 1, height);
    const std::uint64_t strips_per_plane =
        (std::uint64_t{height} + rows_per_strip - 1) / rows_per_strip;
    if (strips_per_plane * plane_count > TIFFNumberOfStrips(tif)) throw damaged("strips missing");
    const std::size_t chunk_row = std::size_t{width} * per_chunk * sample;
    std::vector<std::uint8_t> strip(planes ? chunk_row * rows_per_strip : 0);
    for (std::size_t p = 0; p < plane_count; ++p)
      for (std::uint64_t s = 0; s < strips_per_plane; ++s) {
        const auto y = static_cast<std::uint32_t>(s * rows_per_strip);
        const std::uint32_t rows = std::min(rows_per_strip, height - y);
        const std::size_t n = chunk_row * rows;
        // Interleaved strips decode straight into the image.
        std::uint8_t* to = planes ? strip.data() : out + std::size_t{y} * row_bytes;
        const auto index = static_cast<std::uint32_t>(p * strips_per_plane + s);
        if (TIFFReadEncodedStrip(tif, index, to, static_cast<tmsize_t>(n)) !=
            static_cast<tmsize_t>(n))
          throw damaged("a strip does not decode");
        if (planes) place(strip.data(), width, rows, 0, y, p);
      }
  }
  if (log.failed) throw damaged("");

  DecodedImage decoded;
  decoded.width = static_cast<int>(width);
  decoded.height = static_cast<int>(height);
  decoded.channels = spp;
  decoded.depth = depth;
  decoded.data = out;
  decoded.row_bytes = row_bytes;
  decoded.owner = pixels;
  return decoded;
}

std::vector<std::uint8_t> encode_tiff(const ImageSamples& image, const std::string& what) {
  const bool is_float = image.depth == SampleDepth::F32 || image.depth == SampleDepth::F64;
  const std::size_t sample = sample_size(image.depth);
  const std::size_t packed = static_cast<std::size_t>(image.width) * image.channels * sample;
  std::vector<std::uint8_t> bytes;
  TiffLog log;
  MemoryFile file;
  file.out = &bytes;
  TIFF* tif = open_tiff(file, log, "w", 0);
  const auto error = [&] {
    return IOError("cannot encode " + what + " as TIFF (" +
                   tidy_message(log.failed ? log.message : "libtiff failed") + ")");
  };
  if (!tif) throw error();
  bool ok = true;
  {
    const Closer closer{tif};
    const auto bits = static_cast<std::uint16_t>(8 * sample);
    // Strips of about 64 KiB, as libtiff suggests.
    const auto rows_per_strip = static_cast<std::uint32_t>(std::clamp<std::size_t>(
        (64u << 10) / std::max<std::size_t>(packed, 1), 1, static_cast<std::size_t>(image.height)));
    ok = TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, static_cast<std::uint32_t>(image.width)) &&
         TIFFSetField(tif, TIFFTAG_IMAGELENGTH, static_cast<std::uint32_t>(image.height)) &&
         TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, static_cast<std::uint16_t>(image.channels)) &&
         TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, bits) &&
         TIFFSetField(tif, TIFFTAG_SAMPLEFORMAT,
                      is_float ? SAMPLEFORMAT_IEEEFP : SAMPLEFORMAT_UINT) &&
         TIFFSetField(tif, TIFFTAG_PHOTOMETRIC,
                      image.channels >= 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK) &&
         TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG) &&
         TIFFSetField(tif, TIFFTAG_ORIENTATION, ORIENTATION_TOPLEFT) &&
         TIFFSetField(tif, TIFFTAG_COMPRESSION, COMPRESSION_LZW) &&
         // Differences of neighbouring integer samples compress better; floats are stored as
         // they are, for the readers that know no floating-point predictor.
         TIFFSetField(tif, TIFFTAG_PREDICTOR, is_float ? PREDICTOR_NONE : PREDICTOR_HORIZONTAL) &&
         TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, rows_per_strip);
    if (ok && (image.channels == 2 || image.channels == 4)) {
      const std::uint16_t extra[] = {EXTRASAMPLE_UNASSALPHA};
      ok = TIFFSetField(tif, TIFFTAG_EXTRASAMPLES, 1, extra);
    }
    // libtiff may change the buffer it is given (the predictor), so each strip is a copy.
    std::vector<std::uint8_t> strip;
    const auto* base = static_cast<const std::uint8_t*>(image.data);
    for (int y = 0, s = 0; ok && y < image.height; y += static_cast<int>(rows_per_strip), ++s) {
      const int rows = std::min(static_cast<int>(rows_per_strip), image.height - y);
      strip.resize(packed * static_cast<std::size_t>(rows));
      for (int r = 0; r < rows; ++r)
        std::memcpy(strip.data() + packed * static_cast<std::size_t>(r),
                    base + static_cast<std::size_t>(y + r) * image.row_bytes, packed);
      ok = TIFFWriteEncodedStrip(tif, static_cast<std::uint32_t>(s), strip.data(),
                                 static_cast<tmsize_t>(strip.size())) >= 0;
    }
    ok = ok && TIFFWriteDirectory(tif);
  }
  if (file.out_of_memory) throw std::bad_alloc();
  if (!ok || log.failed) throw error();
  return bytes;
}

}  // namespace basrelief::detail
