#include <zlib.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/core.hpp>
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "basrelief/io.h"
#include "core/atomic_file.h"

namespace basrelief {

namespace {

namespace fs = std::filesystem;

// OpenCV prints warnings of its own on decode failures, and since 4.5 refuses EXR unless an
// environment variable is set before the codec is first used. Both are process-wide, so they are
// set once, before the first image is read or written.
void prepare_opencv_codecs() {
  static const bool done = [] {
    ::setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 0);
    cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
    return true;
  }();
  (void)done;
}

std::vector<uchar> read_file_bytes(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw IOError("cannot read '" + path + "': no such file");
  if (!fs::is_regular_file(path, ec)) throw IOError("cannot read '" + path + "': not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IOError("cannot read '" + path + "': permission denied");
  std::vector<uchar> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (bytes.empty()) throw IOError("cannot read '" + path + "': the file is empty");
  return bytes;
}

std::uint32_t big_endian_u32(const std::vector<uchar>& b, std::size_t at) {
  return (std::uint32_t{b[at]} << 24) | (std::uint32_t{b[at + 1]} << 16) |
         (std::uint32_t{b[at + 2]} << 8) | std::uint32_t{b[at + 3]};
}

// OpenCV expands grey+alpha PNGs to 4 channels, so their channel count is only visible in the
// header. Checking the size there also refuses huge images before they are decoded.
void check_png_header(const std::string& path, const std::vector<uchar>& bytes,
                      std::size_t max_pixels) {
  static const uchar signature[8] = {137, 80, 78, 71, 13, 10, 26, 10};
  if (bytes.size() < 8 || !std::equal(signature, signature + 8, bytes.begin())) return;
  if (bytes.size() < 33) throw IOError("cannot read '" + path + "': truncated PNG");
  const std::uint64_t w = big_endian_u32(bytes, 16), h = big_endian_u32(bytes, 20);
  const int colour_type = bytes[25];
  if (colour_type == 0)
    throw InvalidInputError("'" + path +
                            "' has 1 channel (greyscale); a normal image needs 3 (RGB)");
  if (colour_type == 4)
    throw InvalidInputError("'" + path +
                            "' has 2 channels (grey + alpha); a normal image needs 3 (RGB)");
  if (w * h > max_pixels)
    throw InvalidInputError("'" + path + "' is " + std::to_string(w) + " x " + std::to_string(h) +
                            " pixels, more than --max-pixels " + std::to_string(max_pixels));
  // libpng prints its own complaint on stderr before failing on a damaged file; walking the
  // chunks (length, type, data, CRC) up to IEND catches truncation and corruption first.
  std::size_t at = 8;
  while (true) {
    if (at + 12 > bytes.size()) throw IOError("cannot read '" + path + "': truncated PNG");
    const std::uint32_t length = big_endian_u32(bytes, at);
    if (length > bytes.size() || at + 12 + length > bytes.size())
      throw IOError("cannot read '" + path + "': truncated PNG");
    const uLong crc = crc32(0, bytes.data() + at + 4, static_cast<uInt>(length + 4));
    if (crc != big_endian_u32(bytes, at + 8 + length))
      throw IOError("cannot read '" + path + "': corrupt PNG (bad checksum)");
    const bool end = std::equal(bytes.begin() + static_cast<std::ptrdiff_t>(at + 4),
                                bytes.begin() + static_cast<std::ptrdiff_t>(at + 8), "IEND");
    at += 12 + length;
    if (end) break;
  }
}

cv::Mat decode_image(const std::string& path, const std::vector<uchar>& bytes, int flags) {
  prepare_opencv_codecs();
  cv::Mat image;
  try {
    image = cv::imdecode(bytes, flags);
  } catch (const cv::Exception&) {
    image.release();
  }
  if (image.empty())
    throw IOError("cannot read '" + path + "': not an image in a known format, or truncated");
  return image;
}

std::vector<std::uint8_t> load_mask(const std::string& path, int width, int height) {
  const cv::Mat mask =
      decode_image(path, read_file_bytes(path), cv::IMREAD_GRAYSCALE | cv::IMREAD_ANYDEPTH);
  if (mask.cols != width || mask.rows != height)
    throw InvalidInputError("mask '" + path + "' is " + std::to_string(mask.cols) + " x " +
                            std::to_string(mask.rows) + " but the normal image is " +
                            std::to_string(width) + " x " + std::to_string(height));
  cv::Mat m8;
  mask.convertTo(m8, CV_32F);
  std::vector<std::uint8_t> fg(static_cast<std::size_t>(width) * height);
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c)
      fg[static_cast<std::size_t>(r) * width + c] = m8.at<float>(r, c) > 0 ? 1 : 0;
  return fg;
}

// The background rule of METHOD.md: black or (nearly) flat-facing pixels connected to the border.
std::vector<std::uint8_t> border_connected_background(const std::vector<Eigen::Vector3f>& encoded,
                                                      const std::vector<Eigen::Vector3f>& normals,
                                                      int width, int height, double angle_deg) {
  const std::size_t n = normals.size();
  const float cos_limit = static_cast<float>(std::cos(angle_deg * M_PI / 180.0));
  std::vector<std::uint8_t> candidate(n), fg(n, 1);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f& e = encoded[i];
    const Eigen::Vector3f& v = normals[i];
    const float len = v.norm();
    const bool black = e.maxCoeff() < 0.5f / 255.0f;
    const bool zero = len < 0.05f;
    const bool flat = len > 0.05f && v.z() / len >= cos_limit;
    candidate[i] = (black || zero || flat) ? 1 : 0;
  }
  std::vector<std::size_t> stack;
  auto push = [&](std::size_t i) {
    if (candidate[i] && fg[i]) {
      fg[i] = 0;
      stack.push_back(i);
    }
  };
  for (int c = 0; c < width; ++c) {
    push(static_cast<std::size_t>(c));
    push(static_cast<std::size_t>(height - 1) * width + c);
  }
  for (int r = 0; r < height; ++r) {
    push(static_cast<std::size_t>(r) * width);
    push(static_cast<std::size_t>(r) * width + width - 1);
  }
  while (!stack.empty()) {
    const std::size_t i = stack.back();
    stack.pop_back();
    const int r = static_cast<int>(i / width), c = static_cast<int>(i % width);
    if (c > 0) push(i - 1);
    if (c + 1 < width) push(i + 1);
    if (r > 0) push(i - width);
    if (r + 1 < height) push(i + width);
  }
  return fg;
}

std::string format_double(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

}  // namespace

double slope_curl_rms(const NormalImage& image, bool flip_y, double max_slope) {
  const int w = image.width, h = image.height;
  std::vector<Eigen::Vector2f> slope(image.pixel_count(), Eigen::Vector2f::Zero());
  for (std::size_t i = 0; i < slope.size(); ++i) {
    const Eigen::Vector3f& n = image.normals[i];
    const float nz = std::max(n.z(), 1e-3f);
    Eigen::Vector2f g(-n.x() / nz, (flip_y ? n.y() : -n.y()) / nz);
    const float len = g.norm();
    if (len > max_slope) g *= static_cast<float>(max_slope) / len;
    slope[i] = g;
  }
  double sum = 0;
  std::size_t count = 0;
  for (int r = 0; r + 1 < h; ++r) {
    for (int c = 0; c + 1 < w; ++c) {
      const std::size_t a = image.index(c, r), b = a + 1, d = a + w, e = d + 1;  // d, e: row below
      if (!(image.foreground[a] && image.foreground[b] && image.foreground[d] &&
            image.foreground[e]))
        continue;
      // Row r lies above row r + 1 (y up), so d/dy is (row r) - (row r+1).
      const double dgy_dx = 0.5 * ((slope[b].y() + slope[e].y()) - (slope[a].y() + slope[d].y()));
      const double dgx_dy = 0.5 * ((slope[a].x() + slope[b].x()) - (slope[d].x() + slope[e].x()));
      const double curl = dgy_dx - dgx_dy;
      sum += curl * curl;
      ++count;
    }
  }
  return count ? std::sqrt(sum / static_cast<double>(count)) : 0.0;
}

NormalImage load_normal_image(const std::string& path, const LoadOptions& options,
                              LoadReport* report) {
  LoadReport local;
  LoadReport& rep = report ? *report : local;
  rep = LoadReport{};

  const std::vector<uchar> bytes = read_file_bytes(path);
  check_png_header(path, bytes, options.max_pixels);
  const cv::Mat raw = decode_image(path, bytes, cv::IMREAD_UNCHANGED);
  rep.channels = raw.channels();
  if (raw.channels() == 1)
    throw InvalidInputError("'" + path + "' has 1 channel; a normal image needs 3 (RGB)");
  if (raw.channels() == 2)
    throw InvalidInputError("'" + path + "' has 2 channels; a normal image needs 3 (RGB)");
  if (raw.channels() > 4)
    throw InvalidInputError("'" + path + "' has " + std::to_string(raw.channels()) +
                            " channels; a normal image needs 3 (RGB) or 4 (RGBA)");
  if (static_cast<std::size_t>(raw.cols) * static_cast<std::size_t>(raw.rows) > options.max_pixels)
    throw InvalidInputError("'" + path + "' is " + std::to_string(raw.cols) + " x " +
                            std::to_string(raw.rows) + " pixels, more than --max-pixels " +
                            std::to_string(options.max_pixels));
  if (raw.cols < 2 || raw.rows < 2)
    throw InvalidInputError("'" + path + "' is smaller than 2 x 2 pixels");

  const int w = raw.cols, h = raw.rows, ch = raw.channels();
  NormalImage image;
  image.width = w;
  image.height = h;
  const std::size_t n = image.pixel_count();
  std::vector<Eigen::Vector3f> encoded(n);
  std::vector<float> alpha(ch == 4 ? n : 0);
  // Channel values in [0,1] (or raw floats), read straight from the decoded samples.
  auto read = [&](auto sample, float scale) {
    using T = decltype(sample);
    for (int r = 0; r < h; ++r) {
      const T* row = raw.ptr<T>(r);
      for (int c = 0; c < w; ++c) {
        const T* px = row + static_cast<std::ptrdiff_t>(c) * ch;
        const std::size_t i = static_cast<std::size_t>(r) * w + c;
        // OpenCV stores BGR(A).
        encoded[i] = Eigen::Vector3f(static_cast<float>(px[2]), static_cast<float>(px[1]),
                                     static_cast<float>(px[0])) *
                     scale;
        if (ch == 4) alpha[i] = static_cast<float>(px[3]) * scale;
      }
    }
  };
  switch (raw.depth()) {
    case CV_8U:
      rep.bits = 8;
      read(std::uint8_t{}, 1.0f / 255.0f);
      break;
    case CV_16U:
      rep.bits = 16;
      read(std::uint16_t{}, 1.0f / 65535.0f);
      break;
    case CV_32F:
      rep.bits = 32;
      read(float{}, 1.0f);
      break;
    case CV_64F:
      rep.bits = 64;
      read(double{}, 1.0f);
      break;
    default:
      throw InvalidInputError("'" + path +
                              "' has an unsupported sample type (use 8/16-bit or float)");
  }
  bool any_negative = false;
  if (rep.bits >= 32) {
    for (std::size_t i = 0; i < n; ++i) {
      if (!encoded[i].allFinite())
        throw InvalidInputError("'" + path + "' has NaN or infinite values (pixel " +
                                std::to_string(i % w) + ", " + std::to_string(i / w) + ")");
      any_negative = any_negative || encoded[i].minCoeff() < -1e-3f;
    }
  }
  // Float images are usually stored in [0,1] like integer ones, but some tools write the raw
  // components in [-1,1]; a clearly negative value can only mean the latter.
  const bool raw_components = rep.bits >= 32 && any_negative;
  image.normals.resize(n);
  for (std::size_t i = 0; i < n; ++i)
    image.normals[i] =
        raw_components ? encoded[i] : Eigen::Vector3f((2.0f * encoded[i]).array() - 1.0f);

  if (!options.mask_path.empty()) {
    image.foreground = load_mask(options.mask_path, w, h);
    rep.background_from = "mask";
  } else if (ch == 4 && *std::min_element(alpha.begin(), alpha.end()) < 0.5f) {
    image.foreground.resize(n);
    for (std::size_t i = 0; i < n; ++i) image.foreground[i] = alpha[i] >= 0.5f ? 1 : 0;
    rep.background_from = "alpha";
  } else {
    image.foreground =
        border_connected_background(encoded, image.normals, w, h, options.background_angle_deg);
    const bool any_background =
        std::find(image.foreground.begin(), image.foreground.end(), 0) != image.foreground.end();
    rep.background_from = any_background ? "rule" : "none";
  }

  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Vector3f& v = image.normals[i];
    if (!image.foreground[i]) {
      v = Eigen::Vector3f::UnitZ();
      continue;
    }
    ++rep.foreground_pixels;
    const float len = v.norm();
    if (len < 0.05f) {
      v = Eigen::Vector3f::UnitZ();
      ++rep.repaired_pixels;
      continue;
    }
    bool repaired = std::abs(len - 1.0f) > 0.1f;
    v /= len;
    if (v.z() < options.min_normal_z) {
      const float xy = std::hypot(v.x(), v.y());
      const float nz = options.min_normal_z;
      const float s = xy > 0 ? std::sqrt(1.0f - nz * nz) / xy : 0.0f;
      v = Eigen::Vector3f(v.x() * s, v.y() * s, xy > 0 ? nz : 1.0f);
      repaired = true;
    }
    if (repaired) ++rep.repaired_pixels;
  }
  if (rep.foreground_pixels == 0)
    throw InvalidInputError("'" + path + "' has no foreground: every pixel is background");

  bool flip = false;
  switch (options.normal_y) {
    case NormalY::Up:
      rep.normal_y_decision = "up (as given)";
      break;
    case NormalY::Down:
      flip = true;
      rep.normal_y_decision = "down (as given): y flipped";
      break;
    case NormalY::Auto: {
      rep.curl_as_up = slope_curl_rms(image, false);
      rep.curl_as_down = slope_curl_rms(image, true);
      const std::string figures = "curl " + format_double(rep.curl_as_up) + " read as y-up, " +
                                  format_double(rep.curl_as_down) + " as y-down";
      if (rep.curl_as_down < 0.75 * rep.curl_as_up) {
        flip = true;
        rep.normal_y_decision = "auto: down (DirectX style), y flipped; " + figures;
      } else if (rep.curl_as_up < 0.75 * rep.curl_as_down) {
        rep.normal_y_decision = "auto: up (OpenGL style); " + figures;
      } else {
        rep.normal_y_decision = "auto: ambiguous, assuming up (OpenGL style); " + figures;
      }
      break;
    }
  }
  if (flip)
    for (auto& v : image.normals) v.y() = -v.y();
  rep.flipped_y = flip;
  return image;
}

void save_normal_image(const std::string& path, const NormalImage& image, int bits) {
  const std::string ext = detail::lower_extension(path);
  const bool exr = ext == ".exr";
  if (!exr && ext != ".png" && ext != ".tif" && ext != ".tiff")
    throw InvalidInputError("cannot write '" + path + "': use .png, .tif or .exr");
  if (!exr && bits != 8 && bits != 16)
    throw InvalidInputError("normal images are written with 8 or 16 bits");
  prepare_opencv_codecs();
  const int depth = exr ? CV_32F : (bits == 8 ? CV_8U : CV_16U);
  const double scale = exr ? 1.0 : (bits == 8 ? 255.0 : 65535.0);
  cv::Mat out(image.height, image.width, CV_MAKETYPE(depth, 4));
  for (int r = 0; r < image.height; ++r) {
    for (int c = 0; c < image.width; ++c) {
      const std::size_t i = image.index(c, r);
      const bool fg = image.foreground[i] != 0;
      const Eigen::Vector3f e =
          fg ? Eigen::Vector3f((image.normals[i].array() + 1.0f) * 0.5f) : Eigen::Vector3f::Zero();
      const double px[4] = {e.z() * scale, e.y() * scale, e.x() * scale, fg ? scale : 0.0};
      for (int k = 0; k < 4; ++k) {
        if (depth == CV_32F)
          out.ptr<float>(r)[4 * c + k] = static_cast<float>(px[k]);
        else if (depth == CV_16U)
          out.ptr<std::uint16_t>(r)[4 * c + k] = cv::saturate_cast<std::uint16_t>(px[k]);
        else
          out.ptr<std::uint8_t>(r)[4 * c + k] = cv::saturate_cast<std::uint8_t>(px[k]);
      }
    }
  }
  std::vector<uchar> buf;
  if (!cv::imencode(ext, out, buf)) throw IOError("cannot encode '" + path + "'");
  detail::write_file_atomically(path, [&](std::ostream& os) {
    os.write(reinterpret_cast<const char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
  });
}

}  // namespace basrelief
