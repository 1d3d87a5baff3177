// The PNG (libpng) and TIFF (libtiff) codecs of src/core: bit-exact round trips of every depth and
// channel count, files that OpenCV's decoder (an independent implementation) reads to the same
// samples, the layouts other writers produce (palettes, low bit depths, interlacing, tiles,
// planes, both byte orders, several compressions), and damaged or unusual files refused with one
// line of our own and nothing printed.
#include <gtest/gtest.h>
#include <png.h>
#include <tiffio.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <csetjmp>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <sstream>
#include <vector>

#include "basrelief/io.h"
#include "core/first_touch.h"
#include "core/image_codec.h"
#include "core/raster_codecs.h"
#include "test_helpers.h"

namespace br = basrelief;
namespace bd = basrelief::detail;
using br::testing::TempDir;

namespace {

constexpr std::uint64_t kNoLimit = std::numeric_limits<std::uint64_t>::max();

std::size_t bytes_of(bd::SampleDepth d) {
  switch (d) {
    case bd::SampleDepth::U8:
      return 1;
    case bd::SampleDepth::U16:
      return 2;
    case bd::SampleDepth::F32:
      return 4;
    case bd::SampleDepth::F64:
      break;
  }
  return 8;
}

const char* depth_name(bd::SampleDepth d) {
  switch (d) {
    case bd::SampleDepth::U8:
      return "8-bit";
    case bd::SampleDepth::U16:
      return "16-bit";
    case bd::SampleDepth::F32:
      return "float";
    case bd::SampleDepth::F64:
      break;
  }
  return "double";
}

// Packed samples of one image, with the values that test the edges: 0, the largest value, and
// for floats negative zero, a subnormal, the largest finite value and infinities.
struct Picture {
  int width = 0, height = 0, channels = 0;
  bd::SampleDepth depth = bd::SampleDepth::U8;
  std::vector<std::uint8_t> bytes;
  [[nodiscard]] std::size_t row_bytes() const {
    return static_cast<std::size_t>(width) * channels * bytes_of(depth);
  }
  [[nodiscard]] bd::ImageSamples samples() const {
    bd::ImageSamples s;
    s.width = width;
    s.height = height;
    s.channels = channels;
    s.depth = depth;
    s.data = bytes.data();
    s.row_bytes = row_bytes();
    return s;
  }
};

Picture random_picture(int width, int height, int channels, bd::SampleDepth depth,
                       std::mt19937& random) {
  Picture p{width, height, channels, depth, {}};
  const std::size_t n = static_cast<std::size_t>(width) * height * channels;
  p.bytes.resize(n * bytes_of(depth));
  const auto fill = [&](auto* out, auto special) {
    for (std::size_t i = 0; i < n; ++i) out[i] = special(i);
  };
  switch (depth) {
    case bd::SampleDepth::U8:
      fill(p.bytes.data(), [&](std::size_t i) {
        return static_cast<std::uint8_t>(i < 2 ? 255 * i : random() & 0xff);
      });
      break;
    case bd::SampleDepth::U16:
      fill(reinterpret_cast<std::uint16_t*>(p.bytes.data()), [&](std::size_t i) {
        // 0x0102-like values tell the byte orders apart.
        return static_cast<std::uint16_t>(i < 2 ? 65535 * i : i == 2 ? 0x0102 : random() & 0xffff);
      });
      break;
    case bd::SampleDepth::F32: {
      const float special[] = {0.0f, -0.0f, 1e-40f, FLT_MAX, -FLT_MAX, INFINITY, -INFINITY, 1.0f};
      std::uniform_real_distribution<float> u(-2.0f, 2.0f);
      fill(reinterpret_cast<float*>(p.bytes.data()),
           [&](std::size_t i) { return i < std::size(special) ? special[i] : u(random); });
      break;
    }
    case bd::SampleDepth::F64: {
      const double special[] = {0.0, -0.0, 1e-310, DBL_MAX, -INFINITY, 0.1};
      std::uniform_real_distribution<double> u(-2.0, 2.0);
      fill(reinterpret_cast<double*>(p.bytes.data()),
           [&](std::size_t i) { return i < std::size(special) ? special[i] : u(random); });
      break;
    }
  }
  return p;
}

// True when `decoded` holds exactly the samples of `p` (bit for bit), whatever its row stride.
::testing::AssertionResult same_samples(const Picture& p, const bd::ImageSamples& decoded) {
  if (decoded.width != p.width || decoded.height != p.height || decoded.channels != p.channels ||
      decoded.depth != p.depth)
    return ::testing::AssertionFailure()
           << "decoded as " << decoded.width << " x " << decoded.height << " x " << decoded.channels
           << " " << depth_name(decoded.depth);
  for (int r = 0; r < p.height; ++r)
    if (std::memcmp(static_cast<const std::uint8_t*>(decoded.data) + r * decoded.row_bytes,
                    p.bytes.data() + r * p.row_bytes(), p.row_bytes()) != 0)
      return ::testing::AssertionFailure() << "row " << r << " differs";
  return ::testing::AssertionSuccess();
}

// The same check against OpenCV's reading of a file, whose colours are B, G, R(, A). With
// `premultiplied`, OpenCV is expected to give colours multiplied by alpha (as libtiff's RGBA
// interface, which OpenCV reads 8-bit RGBA TIFF through, does for straight alpha).
::testing::AssertionResult opencv_reads_the_same(const Picture& p, const std::string& path,
                                                 bool premultiplied = false) {
  const cv::Mat m = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (m.empty()) return ::testing::AssertionFailure() << "OpenCV cannot read " << path;
  const int depths[] = {CV_8U, CV_16U, CV_32F, CV_64F};
  if (m.cols != p.width || m.rows != p.height || m.channels() != p.channels ||
      m.depth() != depths[static_cast<int>(p.depth)])
    return ::testing::AssertionFailure() << "OpenCV reads " << m.cols << " x " << m.rows << " x "
                                         << m.channels() << ", depth " << m.depth();
  const std::size_t s = bytes_of(p.depth);
  for (int r = 0; r < p.height; ++r)
    for (int c = 0; c < p.width; ++c)
      for (int k = 0; k < p.channels; ++k) {
        const int from = p.channels >= 3 && k < 3 ? 2 - k : k;
        const std::uint8_t* want = p.bytes.data() + r * p.row_bytes() + c * p.channels * s;
        const std::uint8_t* got = m.ptr<std::uint8_t>(r) + (c * p.channels + from) * s;
        if (premultiplied && k < 3) {
          if (*got != (want[k] * want[3] + 127) / 255)
            return ::testing::AssertionFailure()
                   << "pixel " << c << ", " << r << " channel " << k << ": " << +*got << " for "
                   << +want[k] << " at alpha " << +want[3];
          continue;
        }
        if (std::memcmp(got, want + k * s, s) != 0)
          return ::testing::AssertionFailure() << "pixel " << c << ", " << r << " channel " << k;
      }
  return ::testing::AssertionSuccess();
}

void write_file(const std::string& path, const std::vector<std::uint8_t>& bytes) {
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()),
             static_cast<std::streamsize>(bytes.size()));
}

std::vector<std::uint8_t> read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

bd::DecodedImage decode(const std::vector<std::uint8_t>& bytes, bool grey = false,
                        std::uint64_t max_pixels = kNoLimit) {
  return bd::decode_image(bytes.data(), bytes.size(), "the image", grey, max_pixels);
}

// Everything written on file descriptor 2 while f runs.
std::string stderr_of(const std::function<void()>& f) {
  TempDir dir;
  std::fflush(stderr);
  const int saved = ::dup(2);
  const std::string path = dir.file("stderr.txt");
  FILE* file = std::fopen(path.c_str(), "w");
  ::dup2(::fileno(file), 2);
  f();
  std::fflush(stderr);
  ::dup2(saved, 2);
  ::close(saved);
  std::fclose(file);
  const std::vector<std::uint8_t> bytes = read_file(path);
  return {bytes.begin(), bytes.end()};
}

// A PNG from its IHDR fields and raw scanlines (each led by its filter byte), with extra chunks
// (PLTE, tRNS) before the image data: what other encoders write, made here byte by byte.
std::vector<std::uint8_t> handmade_png(
    std::uint32_t width, std::uint32_t height, int bit_depth, int colour_type,
    const std::vector<std::uint8_t>& scanlines,
    const std::vector<std::pair<std::string, std::string>>& extra = {}) {
  std::string png("\x89PNG\r\n\x1a\n", 8);
  auto be32 = [](std::string& s, std::uint32_t v) {
    for (int k = 3; k >= 0; --k) s.push_back(static_cast<char>((v >> (8 * k)) & 0xff));
  };
  auto chunk = [&](const std::string& type, const std::string& data) {
    be32(png, static_cast<std::uint32_t>(data.size()));
    const std::string body = type + data;
    png += body;
    be32(png, static_cast<std::uint32_t>(crc32(0, reinterpret_cast<const Bytef*>(body.data()),
                                               static_cast<uInt>(body.size()))));
  };
  std::string ihdr;
  be32(ihdr, width);
  be32(ihdr, height);
  ihdr += static_cast<char>(bit_depth);
  ihdr += static_cast<char>(colour_type);
  ihdr += std::string(3, '\0');
  chunk("IHDR", ihdr);
  for (const auto& [type, data] : extra) chunk(type, data);
  uLongf size = compressBound(static_cast<uLong>(scanlines.size()));
  std::string z(size, '\0');
  compress(reinterpret_cast<Bytef*>(z.data()), &size, scanlines.data(),
           static_cast<uLong>(scanlines.size()));
  z.resize(size);
  chunk("IDAT", z);
  chunk("IEND", "");
  return {png.begin(), png.end()};
}

// The same PNG with the bytes of its image data changed and the chunk's CRC made right again:
// damage only the decoder can see.
std::vector<std::uint8_t> damage_idat(std::vector<std::uint8_t> png, std::mt19937& random,
                                      int flips) {
  std::size_t at = 8;
  while (at + 12 <= png.size()) {
    const std::uint32_t n = (std::uint32_t{png[at]} << 24) | (std::uint32_t{png[at + 1]} << 16) |
                            (std::uint32_t{png[at + 2]} << 8) | png[at + 3];
    if (std::memcmp(&png[at + 4], "IDAT", 4) == 0 && n > 0) {
      for (int k = 0; k < flips; ++k)
        png[at + 8 + random() % n] ^= static_cast<std::uint8_t>(1 + random() % 255);
      const std::uint32_t crc = static_cast<std::uint32_t>(crc32(0, &png[at + 4], n + 4));
      for (int k = 0; k < 4; ++k)
        png[at + 8 + n + k] = static_cast<std::uint8_t>(crc >> (24 - 8 * k));
      return png;
    }
    at += 12 + n;
  }
  ADD_FAILURE() << "no IDAT";
  return png;
}

// A TIFF written by libtiff itself (not by basrelief's encoder) in a layout given by `setup`,
// sample (c, r, k) = value(c, r, k) as T, strips or tiles as `tile` (0: strips of 5 rows).
template <class T>
std::vector<std::uint8_t> libtiff_file(const TempDir& dir, const char* mode, int width, int height,
                                       int channels, std::uint16_t compression, bool separate,
                                       std::uint32_t tile,
                                       const std::function<T(int, int, int)>& value,
                                       const std::function<void(TIFF*)>& setup = {}) {
  const std::string path = dir.file("libtiff.tif");
  TIFF* tif = TIFFOpen(path.c_str(), mode);
  EXPECT_NE(tif, nullptr);
  if (!tif) return {};
  const bool is_float = std::is_floating_point_v<T>;
  TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, static_cast<std::uint32_t>(width));
  TIFFSetField(tif, TIFFTAG_IMAGELENGTH, static_cast<std::uint32_t>(height));
  TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, static_cast<std::uint16_t>(channels));
  TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, static_cast<std::uint16_t>(8 * sizeof(T)));
  TIFFSetField(tif, TIFFTAG_SAMPLEFORMAT, is_float ? SAMPLEFORMAT_IEEEFP : SAMPLEFORMAT_UINT);
  TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, channels >= 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK);
  TIFFSetField(tif, TIFFTAG_PLANARCONFIG, separate ? PLANARCONFIG_SEPARATE : PLANARCONFIG_CONTIG);
  TIFFSetField(tif, TIFFTAG_COMPRESSION, compression);
  if (channels == 2 || channels == 4) {
    const std::uint16_t extra[] = {EXTRASAMPLE_UNASSALPHA};
    TIFFSetField(tif, TIFFTAG_EXTRASAMPLES, 1, extra);
  }
  if (tile) {
    TIFFSetField(tif, TIFFTAG_TILEWIDTH, tile);
    TIFFSetField(tif, TIFFTAG_TILELENGTH, tile);
  } else {
    TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, 5u);
  }
  if (setup) setup(tif);
  const int planes = separate ? channels : 1, per = separate ? 1 : channels;
  if (tile) {
    std::vector<T> buffer(static_cast<std::size_t>(tile) * tile * per);
    for (int p = 0; p < planes; ++p)
      for (int y = 0; y < height; y += static_cast<int>(tile))
        for (int x = 0; x < width; x += static_cast<int>(tile)) {
          for (std::uint32_t r = 0; r < tile; ++r)
            for (std::uint32_t c = 0; c < tile; ++c)
              for (int k = 0; k < per; ++k)
                buffer[(r * tile + c) * per + k] =
                    value(std::min(x + static_cast<int>(c), width - 1),
                          std::min(y + static_cast<int>(r), height - 1), separate ? p : k);
          TIFFWriteTile(tif, buffer.data(), static_cast<std::uint32_t>(x),
                        static_cast<std::uint32_t>(y), 0, static_cast<std::uint16_t>(p));
        }
  } else {
    std::vector<T> row(static_cast<std::size_t>(width) * per);
    for (int p = 0; p < planes; ++p)
      for (int y = 0; y < height; ++y) {
        for (int c = 0; c < width; ++c)
          for (int k = 0; k < per; ++k) row[c * per + k] = value(c, y, separate ? p : k);
        TIFFWriteScanline(tif, row.data(), static_cast<std::uint32_t>(y),
                          static_cast<std::uint16_t>(p));
      }
  }
  TIFFClose(tif);
  return read_file(path);
}

template <class T>
::testing::AssertionResult holds_values(const bd::DecodedImage& d, int width, int height,
                                        int channels,
                                        const std::function<T(int, int, int)>& value) {
  if (d.width != width || d.height != height || d.channels != channels ||
      bytes_of(d.depth) != sizeof(T))
    return ::testing::AssertionFailure() << "decoded as " << d.width << " x " << d.height << " x "
                                         << d.channels << " " << depth_name(d.depth);
  for (int r = 0; r < height; ++r) {
    const T* row =
        reinterpret_cast<const T*>(static_cast<const std::uint8_t*>(d.data) + r * d.row_bytes);
    for (int c = 0; c < width; ++c)
      for (int k = 0; k < channels; ++k)
        if (!(row[c * channels + k] == value(c, r, k)))
          return ::testing::AssertionFailure()
                 << "pixel " << c << ", " << r << " channel " << k << ": " << +row[c * channels + k]
                 << " instead of " << +value(c, r, k);
  }
  return ::testing::AssertionSuccess();
}

// Runs f, which must throw one of the library's errors with a one-line message; returns it.
template <class Error, class F>
std::string message_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    return m;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "another exception: " << e.what();
    return e.what();
  }
  ADD_FAILURE() << "no exception";
  return "";
}

}  // namespace

// Written by us and read by us: the same bits, for each depth and channel count the formats hold,
// in images of one strip and of several; read by OpenCV: the same samples, so the files are
// standard ones.
TEST(ImageCodec, RoundTripsAreBitExactAndOpenCvReadsTheFiles) {
  TempDir dir;
  std::mt19937 random(11);
  const std::pair<bd::FileFormat, std::vector<bd::SampleDepth>> formats[] = {
      {bd::FileFormat::Png, {bd::SampleDepth::U8, bd::SampleDepth::U16}},
      {bd::FileFormat::Tiff,
       {bd::SampleDepth::U8, bd::SampleDepth::U16, bd::SampleDepth::F32, bd::SampleDepth::F64}}};
  int checked_by_opencv = 0;
  for (const auto& [format, depths] : formats)
    for (const bd::SampleDepth depth : depths)
      for (int channels = 1; channels <= 4; ++channels)
        for (const auto& [w, h] : {std::pair{37, 23}, std::pair{600, 233}}) {
          const bool png = format == bd::FileFormat::Png;
          SCOPED_TRACE(std::string(png ? "PNG " : "TIFF ") + depth_name(depth) + ", " +
                       std::to_string(channels) + " channels, " + std::to_string(w) + " x " +
                       std::to_string(h));
          const Picture p = random_picture(w, h, channels, depth, random);
          const std::vector<std::uint8_t> bytes = bd::encode_image(format, p.samples(), "it");
          EXPECT_TRUE(same_samples(p, decode(bytes)));
          // OpenCV expands grey + alpha to four channels, reads no 2-channel TIFF and converts
          // no colour of doubles.
          if (channels == 2 || (depth == bd::SampleDepth::F64 && channels > 1)) continue;
          const std::string path = dir.file(png ? "x.png" : "x.tif");
          write_file(path, bytes);
          const bool rgba8_tiff = !png && depth == bd::SampleDepth::U8 && channels == 4;
          EXPECT_TRUE(opencv_reads_the_same(p, path, rgba8_tiff));
          ++checked_by_opencv;
        }
  EXPECT_EQ(checked_by_opencv, 2 * 2 * 3 + 3 * 2 * 3 + 2);
}

// Rows further apart than their samples (a view into a larger buffer) encode as packed ones.
TEST(ImageCodec, RowStrideIsHonoured) {
  std::mt19937 random(3);
  for (const bd::FileFormat format : {bd::FileFormat::Png, bd::FileFormat::Tiff}) {
    const Picture p = random_picture(19, 7, 3, bd::SampleDepth::U16, random);
    const std::size_t stride = p.row_bytes() + 10;
    std::vector<std::uint8_t> padded(stride * p.height, 0xee);
    for (int r = 0; r < p.height; ++r)
      std::memcpy(padded.data() + r * stride, p.bytes.data() + r * p.row_bytes(), p.row_bytes());
    bd::ImageSamples view = p.samples();
    view.data = padded.data();
    view.row_bytes = stride;
    EXPECT_EQ(bd::encode_image(format, view, "it"), bd::encode_image(format, p.samples(), "it"));
    bd::ImageSamples short_rows = p.samples();
    short_rows.row_bytes -= 1;
    EXPECT_THROW(bd::encode_image(format, short_rows, "it"), br::IOError);
  }
  // Float PNG does not exist.
  const Picture f = random_picture(4, 4, 1, bd::SampleDepth::F32, random);
  EXPECT_THROW(bd::encode_image(bd::FileFormat::Png, f.samples(), "it"), br::IOError);
}

// PNG layouts libpng expands: 16-bit samples stored big-endian, palettes with transparency,
// grey of 2 bits, an RGB colour marked transparent, Adam7 interlacing.
TEST(ImageCodec, PngLayoutsOfOtherWritersAreExpanded) {
  // 16-bit grey, two pixels: 0x1234 and 0xfedc, as stored (filter byte 0 first).
  const bd::DecodedImage grey16 = decode(handmade_png(2, 1, 16, 0, {0, 0x12, 0x34, 0xfe, 0xdc}));
  EXPECT_TRUE(holds_values<std::uint16_t>(grey16, 2, 1, 1, [](int c, int, int) {
    return static_cast<std::uint16_t>(c == 0 ? 0x1234 : 0xfedc);
  }));
  // A palette of three colours, the second half transparent; pixels use entries 0, 1, 2, 1.
  const std::string palette("\x0a\x14\x1e\x28\x32\x3c\x46\x50\x5a", 9);
  const bd::DecodedImage indexed = decode(handmade_png(
      4, 1, 8, 3, {0, 0, 1, 2, 1}, {{"PLTE", palette}, {"tRNS", std::string("\xff\x80", 2)}}));
  const int index[] = {0, 1, 2, 1};
  EXPECT_TRUE(holds_values<std::uint8_t>(indexed, 4, 1, 4, [&](int c, int, int k) {
    const int e = index[c];
    return static_cast<std::uint8_t>(k < 3 ? 10 * (3 * e + k + 1) : e == 1 ? 0x80 : 0xff);
  }));
  // 2-bit grey: 0, 1, 2, 3 scale to 0, 85, 170, 255.
  const bd::DecodedImage grey2 = decode(handmade_png(4, 1, 2, 0, {0, 0b00011011}));
  EXPECT_TRUE(holds_values<std::uint8_t>(
      grey2, 4, 1, 1, [](int c, int, int) { return static_cast<std::uint8_t>(85 * c); }));
  // RGB with (1, 2, 3) transparent: alpha 0 there, 255 elsewhere.
  const bd::DecodedImage keyed = decode(handmade_png(
      2, 1, 8, 2, {0, 1, 2, 3, 4, 5, 6}, {{"tRNS", std::string("\0\x01\0\x02\0\x03", 6)}}));
  EXPECT_TRUE(holds_values<std::uint8_t>(keyed, 2, 1, 4, [](int c, int, int k) {
    return static_cast<std::uint8_t>(k < 3 ? 3 * c + k + 1 : c == 0 ? 0 : 255);
  }));

  // Interlaced, written by libpng itself.
  const int w = 13, h = 11;
  const auto value = [](int c, int r, int k) {
    return static_cast<std::uint8_t>(c * 16 + r + 50 * k);
  };
  std::vector<std::uint8_t> rgb(3 * w * h);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      for (int k = 0; k < 3; ++k) rgb[(r * w + c) * 3 + k] = value(c, r, k);
  TempDir dir;
  const std::string path = dir.file("interlaced.png");
  FILE* file = std::fopen(path.c_str(), "wb");
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(png);
  ASSERT_EQ(setjmp(png_jmpbuf(png)), 0);
  png_init_io(png, file);
  png_set_IHDR(png, info, w, h, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_ADAM7,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  std::vector<png_bytep> rows(h);
  for (int r = 0; r < h; ++r) rows[r] = rgb.data() + 3 * w * r;
  png_write_image(png, rows.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  std::fclose(file);
  const std::vector<std::uint8_t> bytes = read_file(path);
  EXPECT_EQ(bytes[8 + 4 + 4 + 12], 1) << "not interlaced";
  EXPECT_TRUE(holds_values<std::uint8_t>(decode(bytes), w, h, 3, value));
}

// TIFF layouts written by libtiff: tiles (partly outside the image), separate planes, big-endian
// byte order, floats, and the usual compressions.
TEST(ImageCodec, TiffLayoutsOfOtherWritersAreRead) {
  TempDir dir;
  const int w = 37, h = 23;
  const auto u8 = [](int c, int r, int k) { return static_cast<std::uint8_t>(c * 6 + r + 40 * k); };
  const auto u16 = [](int c, int r, int k) {
    return static_cast<std::uint16_t>(0x0102 + c * 1000 + r * 7 + 13000 * k);
  };
  const auto f32 = [](int c, int r, int k) { return 0.25f * c - 0.125f * r + 100.0f * k; };
  const auto f64 = [](int c, int r, int k) { return 1e-3 * c + 1e3 * r - 7.5 * k; };
  int n = 0;
  for (const char* mode : {"w", "wb"})  // little-endian, big-endian
    for (const std::uint16_t compression :
         {COMPRESSION_NONE, COMPRESSION_LZW, COMPRESSION_ADOBE_DEFLATE, COMPRESSION_PACKBITS})
      for (const bool separate : {false, true})
        for (const std::uint32_t tile : {0u, 16u}) {
          SCOPED_TRACE(std::string(mode) + ", compression " + std::to_string(compression) +
                       (separate ? ", planes" : ", interleaved") + (tile ? ", tiles" : ", strips"));
          for (int channels : {1, 3, 4}) {
            SCOPED_TRACE(std::to_string(channels) + " channels");
            EXPECT_TRUE(holds_values<std::uint8_t>(
                decode(libtiff_file<std::uint8_t>(dir, mode, w, h, channels, compression, separate,
                                                  tile, u8)),
                w, h, channels, u8));
            EXPECT_TRUE(holds_values<std::uint16_t>(
                decode(libtiff_file<std::uint16_t>(dir, mode, w, h, channels, compression, separate,
                                                   tile, u16)),
                w, h, channels, u16));
          }
          EXPECT_TRUE(holds_values<float>(
              decode(libtiff_file<float>(dir, mode, w, h, 3, compression, separate, tile, f32)), w,
              h, 3, f32));
          EXPECT_TRUE(holds_values<double>(
              decode(libtiff_file<double>(dir, mode, w, h, 2, compression, separate, tile, f64)), w,
              h, 2, f64));
          ++n;
        }
  EXPECT_EQ(n, 32);
  // The float predictor, as GDAL writes floats.
  const auto predicted = libtiff_file<float>(
      dir, "w", w, h, 3, COMPRESSION_ADOBE_DEFLATE, false, 0, f32,
      [](TIFF* tif) { TIFFSetField(tif, TIFFTAG_PREDICTOR, PREDICTOR_FLOATINGPOINT); });
  EXPECT_TRUE(holds_values<float>(decode(predicted), w, h, 3, f32));
}

// Layouts that are not an image to read as normals or a mask are refused by name, not guessed.
TEST(ImageCodec, UnusualTiffLayoutsAreRefusedWithAClearMessage) {
  TempDir dir;
  const auto zero8 = [](int, int, int) { return std::uint8_t{0}; };
  const auto refused = [&](const std::vector<std::uint8_t>& bytes) {
    return message_of<br::InvalidInputError>([&] { decode(bytes); });
  };
  const std::string palette = refused(libtiff_file<std::uint8_t>(
      dir, "w", 8, 8, 1, COMPRESSION_NONE, false, 0, zero8, [](TIFF* tif) {
        TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_PALETTE);
        static std::uint16_t map[256] = {};
        TIFFSetField(tif, TIFFTAG_COLORMAP, map, map, map);
      }));
  EXPECT_NE(palette.find("palette colour"), std::string::npos) << palette;
  EXPECT_NE(palette.find("basrelief reads grey or RGB TIFF"), std::string::npos) << palette;
  const std::string white = refused(libtiff_file<std::uint8_t>(
      dir, "w", 8, 8, 1, COMPRESSION_NONE, false, 0, zero8,
      [](TIFF* tif) { TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISWHITE); }));
  EXPECT_NE(white.find("white-is-zero"), std::string::npos) << white;
  const std::string signed16 = refused(libtiff_file<std::uint16_t>(
      dir, "w", 8, 8, 1, COMPRESSION_NONE, false, 0, [](int, int, int) { return std::uint16_t{0}; },
      [](TIFF* tif) { TIFFSetField(tif, TIFFTAG_SAMPLEFORMAT, SAMPLEFORMAT_INT); }));
  EXPECT_NE(signed16.find("16-bit signed integer samples"), std::string::npos) << signed16;
  const std::string five = refused(libtiff_file<std::uint8_t>(
      dir, "w", 8, 8, 5, COMPRESSION_NONE, false, 0, zero8, [](TIFF* tif) {
        const std::uint16_t extra[] = {EXTRASAMPLE_UNASSALPHA, EXTRASAMPLE_UNSPECIFIED};
        TIFFSetField(tif, TIFFTAG_EXTRASAMPLES, 2, extra);
      }));
  EXPECT_NE(five.find("5 samples per pixel"), std::string::npos) << five;
  // One bit a sample (a bilevel scan).
  const std::string path = dir.file("bilevel.tif");
  TIFF* tif = TIFFOpen(path.c_str(), "w");
  TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, 8u);
  TIFFSetField(tif, TIFFTAG_IMAGELENGTH, 2u);
  TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, 1);
  TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
  std::uint8_t row = 0xa5;
  TIFFWriteScanline(tif, &row, 0, 0);
  TIFFWriteScanline(tif, &row, 1, 0);
  TIFFClose(tif);
  const std::string bilevel = refused(read_file(path));
  EXPECT_NE(bilevel.find("1-bit unsigned integer samples"), std::string::npos) << bilevel;
  // Tiles far larger than the image they hold.
  const std::string huge_tiles =
      refused(libtiff_file<std::uint8_t>(dir, "w", 4, 4, 1, COMPRESSION_LZW, false, 2048, zero8));
  EXPECT_NE(huge_tiles.find("tiles of 2048 x 2048"), std::string::npos) << huge_tiles;
}

// With grey, each pixel is its largest colour sample (alpha left out), so a mask is nonzero
// wherever its colour is.
TEST(ImageCodec, GreyIsTheLargestColourSample) {
  std::mt19937 random(5);
  for (const bd::FileFormat format : {bd::FileFormat::Png, bd::FileFormat::Tiff})
    for (int channels = 1; channels <= 4; ++channels) {
      const Picture p = random_picture(9, 5, channels, bd::SampleDepth::U16, random);
      const bd::DecodedImage g = decode(bd::encode_image(format, p.samples(), "it"), true);
      ASSERT_EQ(g.channels, 1);
      const auto* in = reinterpret_cast<const std::uint16_t*>(p.bytes.data());
      const int colours = channels >= 3 ? 3 : 1;
      EXPECT_TRUE(holds_values<std::uint16_t>(g, 9, 5, 1, [&](int c, int r, int) {
        const std::uint16_t* px = in + (r * 9 + c) * channels;
        return *std::max_element(px, px + colours);
      })) << channels;
    }
}

// The size limit holds in the decoders too, for sizes the header check does not read (here a
// TIFF width of type BYTE, which libtiff accepts).
TEST(ImageCodec, TheSizeLimitHoldsInTheDecoder) {
  std::mt19937 random(1);
  const Picture p = random_picture(40, 30, 3, bd::SampleDepth::U8, random);
  for (const bd::FileFormat format : {bd::FileFormat::Png, bd::FileFormat::Tiff}) {
    const std::vector<std::uint8_t> bytes = bd::encode_image(format, p.samples(), "it");
    EXPECT_NO_THROW(decode(bytes, false, 1200));
    try {
      decode(bytes, false, 1199);
      ADD_FAILURE() << "over the limit";
    } catch (const br::InvalidInputError& e) {
      EXPECT_EQ(e.parameter(), "max_pixels");
      EXPECT_STREQ(e.what(), "the image is 40 x 30 pixels, more than the limit of 1199");
    }
  }
  // 200 x 200 grey, uncompressed, its width and length tags of type BYTE.
  std::vector<std::uint8_t> t = {'I', 'I', 42, 0, 8, 0, 0, 0};
  auto le = [&](std::uint64_t v, int bytes) {
    for (int k = 0; k < bytes; ++k) t.push_back(static_cast<std::uint8_t>((v >> (8 * k)) & 0xff));
  };
  const std::uint32_t strip_at = 8 + 2 + 7 * 12 + 4;
  le(7, 2);
  const std::uint32_t entries[7][3] = {{256, 1, 200},  {257, 1, 200},      {258, 3, 8},
                                       {262, 3, 1},    {273, 4, strip_at}, {278, 3, 200},
                                       {279, 4, 40000}};
  for (const auto& [tag, type, value] : entries) {
    le(tag, 2);
    le(type, 2);
    le(1, 4);
    le(value, 4);
  }
  le(0, 4);
  t.resize(t.size() + 40000, 7);
  EXPECT_EQ(bd::read_image_header(t.data(), t.size(), "it").width, 0);
  EXPECT_NO_THROW(decode(t));
  br::LoadOptions small;
  small.max_pixels = 10000;
  try {
    br::decode_normal_image(t.data(), t.size(), small);
    ADD_FAILURE() << "over the limit";
  } catch (const br::InvalidInputError& e) {
    EXPECT_EQ(e.parameter(), "max_pixels");
  }
}

// Damage the header checks cannot see (image data changed behind a valid CRC, a strip or tile
// changed), truncation and garbage: a library error of one line, and not a byte on stderr from
// libpng or libtiff.
TEST(ImageCodec, DamagedFilesAreRefusedAndNothingIsPrinted) {
  std::mt19937 random(21);
  TempDir dir;
  std::vector<std::pair<std::string, std::vector<std::uint8_t>>> files;
  const Picture p8 = random_picture(48, 40, 3, bd::SampleDepth::U8, random);
  const Picture p16 = random_picture(48, 40, 4, bd::SampleDepth::U16, random);
  const Picture pf = random_picture(48, 40, 3, bd::SampleDepth::F32, random);
  files.emplace_back("png8", bd::encode_image(bd::FileFormat::Png, p8.samples(), "it"));
  files.emplace_back("png16", bd::encode_image(bd::FileFormat::Png, p16.samples(), "it"));
  files.emplace_back("tiff8", bd::encode_image(bd::FileFormat::Tiff, p8.samples(), "it"));
  files.emplace_back("tiff16", bd::encode_image(bd::FileFormat::Tiff, p16.samples(), "it"));
  files.emplace_back("tiff-float", bd::encode_image(bd::FileFormat::Tiff, pf.samples(), "it"));
  files.emplace_back("tiled-deflate",
                     libtiff_file<std::uint16_t>(dir, "wb", 40, 30, 3, COMPRESSION_ADOBE_DEFLATE,
                                                 true, 16, [](int c, int r, int k) {
                                                   return static_cast<std::uint16_t>(c * r + k);
                                                 }));
  int refused = 0, decoded = 0;
  const std::string printed = stderr_of([&] {
    for (const auto& [name, bytes] : files) {
      SCOPED_TRACE(name);
      const bool png = name.rfind("png", 0) == 0;
      std::vector<std::vector<std::uint8_t>> variants;
      for (int trial = 0; trial < 40; ++trial) {
        if (png) {
          variants.push_back(damage_idat(bytes, random, 1 + trial % 6));
        } else {
          std::vector<std::uint8_t> d = bytes;  // past the 8-byte header: strips, tiles, IFD
          for (int k = 0; k < 1 + trial % 6; ++k)
            d[8 + random() % (d.size() - 8)] ^= static_cast<std::uint8_t>(1 + random() % 255);
          variants.push_back(d);
        }
      }
      for (std::size_t cut = 0; cut < bytes.size(); cut += 1 + bytes.size() / 23)
        variants.emplace_back(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(cut));
      for (const auto& v : variants) {
        for (const bool grey : {false, true}) {
          try {
            bd::decode_image(v.data(), v.size(), "it", grey, 1u << 20);
            ++decoded;
          } catch (const br::Error& e) {
            EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
            ++refused;
          } catch (const std::exception& e) {
            ADD_FAILURE() << "another exception: " << e.what();
          }
        }
      }
    }
  });
  EXPECT_EQ(printed, "");
  EXPECT_GT(refused, 200);
  std::printf("damaged or cut files: %d refused, %d still decode\n", refused, decoded);
}

// The messages say what was found, in our words around libpng's and libtiff's.
TEST(ImageCodec, MessagesNameTheFileAndTheDamage) {
  std::mt19937 random(8);
  const Picture p = random_picture(64, 64, 3, bd::SampleDepth::U8, random);
  const std::vector<std::uint8_t> png =
      damage_idat(bd::encode_image(bd::FileFormat::Png, p.samples(), "it"), random, 30);
  const std::string m = message_of<br::IOError>(
      [&] { bd::decode_image(png.data(), png.size(), "'n.png'", false, kNoLimit); });
  EXPECT_EQ(m.rfind("cannot read 'n.png': damaged PNG (", 0), 0u) << m;
  const std::string garbage = "not an image";
  const std::string other = message_of<br::IOError>([&] {
    bd::decode_image(reinterpret_cast<const std::uint8_t*>(garbage.data()), garbage.size(),
                     "'n.jpg'", false, kNoLimit);
  });
  EXPECT_EQ(other, "cannot read 'n.jpg': not a PNG, TIFF or OpenEXR image");
}

namespace {

// A PNG written by libpng with the given filters (PNG_FILTER_*), its data in IDATs of 64 bytes
// when `many_idats`, a gAMA chunk before it and a tEXt after. False if libpng failed.
bool write_with_libpng(const std::string& path, int w, int h, int bits, int colour, int filters,
                       bool many_idats, std::vector<std::uint8_t>& stored) {
  FILE* file = std::fopen(path.c_str(), "wb");
  if (!file) return false;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(png);
  const std::size_t row_bytes = stored.size() / static_cast<std::size_t>(h);
  std::vector<png_bytep> rows(static_cast<std::size_t>(h));
  for (int r = 0; r < h; ++r) rows[r] = stored.data() + static_cast<std::size_t>(r) * row_bytes;
  png_text text{};
  text.compression = PNG_TEXT_COMPRESSION_NONE;
  text.key = const_cast<png_charp>("Comment");
  text.text = const_cast<png_charp>("after the data");
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    std::fclose(file);
    return false;
  }
  png_init_io(png, file);
  png_set_IHDR(png, info, w, h, bits, colour, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_set_filter(png, PNG_FILTER_TYPE_BASE, filters);
  if (many_idats) png_set_compression_buffer_size(png, 64);
  png_set_gAMA(png, info, 0.45455);
  png_write_info(png, info);
  png_write_image(png, rows.data());
  png_set_text(png, info, &text, 1);
  png_write_end(png, info);
  png_destroy_write_struct(&png, &info);
  return std::fclose(file) == 0;
}

}  // namespace

// The common PNG (8/16-bit grey, grey + alpha, RGB, RGBA, not interlaced, no palette or tRNS)
// is decoded without libpng since session 6: written by libpng with each filter (and all of them
// adaptively), in one IDAT or in many, with ancillary chunks before and after the data, it reads
// back as the samples written.
TEST(ImageCodec, CommonPngsReadBackAsWrittenWithEveryFilterAndManyIdats) {
  TempDir dir;
  const int w = 37, h = 23;
  int files = 0;
  for (const int colour : {PNG_COLOR_TYPE_GRAY, PNG_COLOR_TYPE_GRAY_ALPHA, PNG_COLOR_TYPE_RGB,
                           PNG_COLOR_TYPE_RGB_ALPHA})
    for (const int bits : {8, 16})
      for (const int filters : {PNG_FILTER_NONE, PNG_FILTER_SUB, PNG_FILTER_UP, PNG_FILTER_AVG,
                                PNG_FILTER_PAETH, PNG_ALL_FILTERS})
        for (const bool many_idats : {false, true}) {
          const int channels = colour == PNG_COLOR_TYPE_GRAY         ? 1
                               : colour == PNG_COLOR_TYPE_GRAY_ALPHA ? 2
                               : colour == PNG_COLOR_TYPE_RGB        ? 3
                                                                     : 4;
          const auto value = [&](int c, int r, int k) {  // smooth and rough parts, every byte used
            const int v = (c * 977 + r * 131 + k * 40503 + (c * r) % 7 * 3001) & 0xffff;
            return static_cast<std::uint16_t>(bits == 8 ? v & 0xff : v);
          };
          const std::size_t bytes_per_sample = static_cast<std::size_t>(bits / 8);
          std::vector<std::uint8_t> stored(static_cast<std::size_t>(w * h * channels) *
                                           bytes_per_sample);
          for (int r = 0; r < h; ++r)
            for (int c = 0; c < w; ++c)
              for (int k = 0; k < channels; ++k) {
                const std::size_t i = static_cast<std::size_t>((r * w + c) * channels + k);
                const std::uint16_t v = value(c, r, k);
                if (bits == 8) {
                  stored[i] = static_cast<std::uint8_t>(v);
                } else {  // big-endian, as PNG stores it
                  stored[2 * i] = static_cast<std::uint8_t>(v >> 8);
                  stored[2 * i + 1] = static_cast<std::uint8_t>(v & 0xff);
                }
              }
          const std::string path = dir.file("common.png");
          ASSERT_TRUE(write_with_libpng(path, w, h, bits, colour, filters, many_idats, stored));
          const std::vector<std::uint8_t> bytes = read_file(path);
          const std::optional<bd::DecodedImage> common =
              bd::decode_common_png(bytes.data(), bytes.size(), "it", kNoLimit);
          ASSERT_TRUE(common.has_value());
          const bd::DecodedImage& d = *common;
          SCOPED_TRACE(std::to_string(colour) + " " + std::to_string(bits) + " " +
                       std::to_string(filters) + (many_idats ? " many IDATs" : ""));
          if (bits == 8)
            EXPECT_TRUE(holds_values<std::uint8_t>(d, w, h, channels, [&](int c, int r, int k) {
              return static_cast<std::uint8_t>(value(c, r, k));
            }));
          else
            EXPECT_TRUE(holds_values<std::uint16_t>(d, w, h, channels, value));
          ++files;
        }
  EXPECT_EQ(files, 96);
  // What libpng expands is left to it: a palette with transparency, 2-bit grey, a colour key;
  // so are damaged files (a CRC wrong, the data cut short).
  const std::string palette("\x0a\x14\x1e\x28\x32\x3c\x46\x50\x5a", 9);
  const std::vector<std::uint8_t> grey8 = handmade_png(4, 1, 8, 0, {0, 1, 2, 3, 4});
  std::vector<std::uint8_t> bad_crc = grey8;
  bad_crc[8 + 8 + 13] ^= 1;                                              // IHDR's CRC
  const std::vector<std::uint8_t> cut(grey8.begin(), grey8.end() - 12);  // no IEND
  for (const std::vector<std::uint8_t>& other :
       {handmade_png(4, 1, 8, 3, {0, 0, 1, 2, 1}, {{"PLTE", palette}}),
        handmade_png(4, 1, 2, 0, {0, 0b00011011}),
        handmade_png(2, 1, 8, 2, {0, 1, 2, 3, 4, 5, 6},
                     {{"tRNS", std::string("\0\x01\0\x02\0\x03", 6)}}),
        bad_crc, cut})
    EXPECT_FALSE(bd::decode_common_png(other.data(), other.size(), "it", kNoLimit).has_value());
  EXPECT_TRUE(bd::decode_common_png(grey8.data(), grey8.size(), "it", kNoLimit).has_value());
}

// touch_pages writes a zero byte at the start of every 4 KiB page of the range, the last partial
// page's included, and nothing else; on all threads above 8 MB.
TEST(FirstTouch, TouchPagesZeroesTheFirstByteOfEachPageOnly) {
  for (const std::size_t bytes :
       {std::size_t{1}, std::size_t{4097}, std::size_t{9} << 20, (std::size_t{9} << 20) + 123}) {
    std::vector<std::uint8_t> buffer(bytes + 1, 0xab);
    basrelief::detail::touch_pages(buffer.data(), bytes);
    std::size_t wrong = 0;
    for (std::size_t i = 0; i < bytes; ++i) wrong += buffer[i] != (i % 4096 == 0 ? 0 : 0xab);
    EXPECT_EQ(wrong, 0u) << bytes;
    EXPECT_EQ(buffer[bytes], 0xab) << bytes;  // past the range
  }
}

// The allocator leaves value-initialised elements alone, but constructs with the values given.
TEST(FirstTouch, DefaultInitVectorsKeepTheValuesTheyAreGiven) {
  std::vector<int, basrelief::detail::DefaultInitAllocator<int>> v(1000, 7);
  v.push_back(8);
  v.resize(1005);
  ASSERT_EQ(v.size(), 1005u);
  EXPECT_EQ(std::count(v.begin(), v.begin() + 1000, 7), 1000);
  EXPECT_EQ(v[1000], 8);
}
