#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <ostream>
#include <type_traits>
#include <utility>

#include "basrelief/io.h"
#include "core/atomic_file.h"
#include "core/first_touch.h"
#include "core/image_codec.h"
#include "io/background.h"
#include "io/image_input.h"

namespace basrelief {

namespace {

// Pixels from which the samples are read on all threads.
constexpr std::size_t kParallelFrom = std::size_t{1} << 16;

using detail::DecodedImage;
using detail::exceeds;
using detail::SampleDepth;
using detail::SampleView;
using detail::too_many_pixels;

std::string format_double(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

// slope_curl_rms(image, false) and slope_curl_rms(image, true) in one pass, bit for bit: the
// slope read as y-down is the y-up one with g_y negated (the same magnitude, so the same clamp),
// which negates d g_y / dx exactly; each reading's sum runs over the quads in the same order.
// Without the two slope images (7 MB each at 1024 px) and their second computation: the y
// decision was 77M of the load's 510M instructions (callgrind).
std::pair<double, double> slope_curl_rms_both(const NormalImage& image, double max_slope = 5.0) {
  const int w = image.width, h = image.height;
  std::vector<Eigen::Vector2f> rows(2 * static_cast<std::size_t>(w));  // rows r and r + 1 (y-up)
  auto slopes_of_row = [&](int r, Eigen::Vector2f* out) {
    for (int c = 0; c < w; ++c) {
      const Eigen::Vector3f& n = image.normals[image.index(c, r)];
      const float nz = std::max(n.z(), 1e-3f);
      Eigen::Vector2f g(-n.x() / nz, -n.y() / nz);
      const float len = g.norm();
      if (len > max_slope) g *= static_cast<float>(max_slope) / len;
      out[c] = g;
    }
  };
  double sum_up = 0, sum_down = 0;
  std::size_t count = 0;
  Eigen::Vector2f* above = rows.data();
  Eigen::Vector2f* below = rows.data() + w;
  if (h > 0) slopes_of_row(0, above);
  for (int r = 0; r + 1 < h; ++r) {
    slopes_of_row(r + 1, below);
    for (int c = 0; c + 1 < w; ++c) {
      const std::size_t a = image.index(c, r), b = a + 1, d = a + w, e = d + 1;
      if (!(image.foreground[a] && image.foreground[b] && image.foreground[d] &&
            image.foreground[e]))
        continue;
      const Eigen::Vector2f &sa = above[c], &sb = above[c + 1], &sd = below[c], &se = below[c + 1];
      const double dgy_dx = 0.5 * ((sb.y() + se.y()) - (sa.y() + sd.y()));
      const double dgx_dy = 0.5 * ((sa.x() + sb.x()) - (sd.x() + se.x()));
      const double up = dgy_dx - dgx_dy, down = -dgy_dx - dgx_dy;
      sum_up += up * up;
      sum_down += down * down;
      ++count;
    }
    std::swap(above, below);
  }
  if (!count) return {0.0, 0.0};
  return {std::sqrt(sum_up / static_cast<double>(count)),
          std::sqrt(sum_down / static_cast<double>(count))};
}

// The one implementation behind every way in: samples to normals, background, repairs, y.
// `name` is how messages refer to the image ("'normals.png'", "the image").
NormalImage build_normal_image(const SampleView& px, const std::string& name,
                               const LoadOptions& options, LoadReport& rep) {
  const int ch = px.channels;
  rep.channels = ch;
  if (ch == 1) throw InvalidInputError(name + " has 1 channel; a normal image needs 3 (RGB)");
  if (ch == 2) throw InvalidInputError(name + " has 2 channels; a normal image needs 3 (RGB)");
  if (ch < 1 || ch > 4)
    throw InvalidInputError(name + " has " + std::to_string(ch) +
                            " channels; a normal image needs 3 (RGB) or 4 (RGBA)");
  if (exceeds(px.width, px.height, options.max_pixels))
    throw InvalidInputError(too_many_pixels(name, px.width, px.height, options.max_pixels),
                            "max_pixels");
  if (px.width < 2 || px.height < 2)
    throw InvalidInputError(name + " is smaller than 2 x 2 pixels");

  const int w = px.width, h = px.height;
  NormalImage image;
  image.width = w;
  image.height = h;
  const std::size_t n = image.pixel_count();
  // The samples are read twice: once as the background decision's channel values, which are
  // freed before the normals are made in a second pass. Held at once, the two arrays raised the
  // load's peak, the run's highest at 4096 px in adaptive mode, by 12 bytes a pixel.
  // `sink(i, e, alpha)` takes pixel i's channel values in [0,1] (or raw floats).
  auto read = [&](auto sample, float scale, auto&& sink) {
    using T = decltype(sample);
    // Each pixel's sink writes its own elements only; in parallel, the first touch of the
    // arrays (12-16 bytes a pixel) is made on every thread.
#pragma omp parallel for schedule(static) if (n >= kParallelFrom)
    for (int r = 0; r < h; ++r) {
      const T* row = reinterpret_cast<const T*>(static_cast<const char*>(px.data) +
                                                static_cast<std::size_t>(r) * px.row_bytes);
      for (int c = 0; c < w; ++c) {
        const T* p = row + static_cast<std::ptrdiff_t>(c) * ch;
        const std::size_t i = static_cast<std::size_t>(r) * w + c;
        const Eigen::Vector3f e =
            Eigen::Vector3f(static_cast<float>(p[0]), static_cast<float>(p[1]),
                            static_cast<float>(p[2])) *
            scale;
        sink(i, e, ch == 4 ? static_cast<float>(p[3]) * scale : 0.0f);
      }
    }
  };
  auto read_all = [&](auto&& sink) {
    switch (px.type) {
      case SampleType::UInt8:
        return read(std::uint8_t{}, 1.0f / 255.0f, sink);
      case SampleType::UInt16:
        return read(std::uint16_t{}, 1.0f / 65535.0f, sink);
      case SampleType::Float32:
        return read(float{}, 1.0f, sink);
      case SampleType::Float64:
        return read(double{}, 1.0f, sink);
    }
  };
  switch (px.type) {
    case SampleType::UInt8:
      rep.bits = 8;
      break;
    case SampleType::UInt16:
      rep.bits = 16;
      break;
    case SampleType::Float32:
      rep.bits = 32;
      break;
    case SampleType::Float64:
      rep.bits = 64;
      break;
  }
  const bool is_float = px.type == SampleType::Float32 || px.type == SampleType::Float64;
  bool any_negative = false;
  {
    // The channel values, in the background decision's own form.
    // Left uninitialised by their constructors: the reading below writes every element.
    std::vector<detail::Pixel<3>, detail::DefaultInitAllocator<detail::Pixel<3>>> encoded(n);
    std::vector<float, detail::DefaultInitAllocator<float>> alpha(ch == 4 ? n : 0);
    read_all([&](std::size_t i, const Eigen::Vector3f& e, float a) {
      encoded[i] = {e.x(), e.y(), e.z()};
      if (ch == 4) alpha[i] = a;
    });
    if (is_float) {
      for (std::size_t i = 0; i < n; ++i) {
        const Eigen::Map<const Eigen::Vector3f> e(encoded[i].data());
        if (!e.allFinite() || (ch == 4 && !std::isfinite(alpha[i])))
          throw InvalidInputError(name + " has NaN or infinite values (pixel " +
                                  std::to_string(i % w) + ", " + std::to_string(i / w) + ")");
        any_negative = any_negative || e.minCoeff() < -1e-3f;
      }
    }
    detail::BackgroundDecision bg =
        detail::decide_background(encoded, w, h,
                                  {options.background, detail::mask_source(options), alpha, false,
                                   1.0, 255.0, "the normal image"});
    image.foreground = std::move(bg.foreground);
    rep.background_from = std::move(bg.from);
    rep.background_decision = std::move(bg.decision);
    rep.background_pixels = bg.background_pixels;
    rep.background_colour = std::move(bg.colour);
    rep.warnings = std::move(bg.warnings);
  }
  // Float images are usually stored in [0,1] like integer ones, but some tools write the raw
  // components in [-1,1]; a clearly negative value can only mean the latter.
  const bool raw_components = is_float && (px.encoding == FloatEncoding::Components ||
                                           (px.encoding == FloatEncoding::Auto && any_negative));
  image.normals.resize(n);
  read_all([&](std::size_t i, const Eigen::Vector3f& e, float) {
    image.normals[i] = raw_components ? e : Eigen::Vector3f((2.0f * e).array() - 1.0f);
  });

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
    throw InvalidInputError(name + " has no foreground: every pixel is background (" +
                            rep.background_decision + ")");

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
      const std::pair<double, double> curl = slope_curl_rms_both(image);
      rep.curl_as_up = curl.first;
      rep.curl_as_down = curl.second;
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

// Grey PNGs are refused from the header, with the channels named. Checking the size there also
// refuses huge images before they are decoded.
void check_normal_header(const detail::ImageHeader& header, const std::string& name,
                         const LoadOptions& options) {
  if (header.png_colour_type == 0)
    throw InvalidInputError(name + " has 1 channel (greyscale); a normal image needs 3 (RGB)");
  if (header.png_colour_type == 4)
    throw InvalidInputError(name + " has 2 channels (grey + alpha); a normal image needs 3 (RGB)");
  if (exceeds(header.width, header.height, options.max_pixels))
    throw InvalidInputError(too_many_pixels(name, header.width, header.height, options.max_pixels),
                            "max_pixels");
}

NormalImage decode_bytes(const std::uint8_t* data, std::size_t size, const std::string& name,
                         const LoadOptions& options, LoadReport* report) {
  LoadReport local;
  LoadReport& rep = report ? *report : local;
  rep = LoadReport{};
  detail::check_mask_given_once(options);
  if (data == nullptr || size == 0) throw IOError("cannot read " + name + ": no bytes");
  check_normal_header(detail::read_image_header(data, size, name), name, options);
  const DecodedImage decoded = detail::decode_image(data, size, name, false, options.max_pixels);
  const SampleView view = detail::view_of(decoded);
  return build_normal_image(view, name, options, rep);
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
  const std::string name = "'" + path + "'";
  detail::check_mask_given_once(options);
  const std::vector<std::uint8_t> bytes = detail::read_file_bytes(path, name);
  return decode_bytes(bytes.data(), bytes.size(), name, options, report);
}

NormalImage ImageFile::normal_image(const LoadOptions& options, LoadReport* report) const {
  LoadReport local;
  LoadReport& rep = report ? *report : local;
  rep = LoadReport{};
  detail::check_mask_given_once(options);
  check_normal_header(impl_->header, impl_->name, options);
  return build_normal_image(detail::view_of(impl_->decoded), impl_->name, options, rep);
}

NormalImage decode_normal_image(const std::uint8_t* data, std::size_t size,
                                const LoadOptions& options, LoadReport* report) {
  return decode_bytes(data, size, "the image", options, report);
}

NormalImage normal_image_from_samples(const PixelSamples& samples, const LoadOptions& options,
                                      LoadReport* report) {
  LoadReport local;
  LoadReport& rep = report ? *report : local;
  rep = LoadReport{};
  detail::check_mask_given_once(options);
  const std::string name = "the image";
  detail::require_sample_grid(samples, name);
  // Any other count of channels is refused by build_normal_image, with its own message.
  if (samples.channels == 3 || samples.channels == 4)
    return build_normal_image(detail::checked_sample_view(samples, name, options.max_pixels), name,
                              options, rep);
  SampleView view;
  view.data = samples.data;
  view.width = samples.width;
  view.height = samples.height;
  view.channels = samples.channels;
  view.type = samples.type;
  return build_normal_image(view, name, options, rep);
}

ImageFormat image_format_of(const std::string& path) {
  const std::string ext = detail::lower_extension(path);
  if (ext == ".png") return ImageFormat::Png;
  if (ext == ".tif" || ext == ".tiff") return ImageFormat::Tiff;
  if (ext == ".exr") return ImageFormat::Exr;
  throw InvalidInputError("cannot write '" + path + "': use .png, .tif or .exr");
}

void save_normal_image(std::ostream& out, const NormalImage& image, ImageFormat format, int bits) {
  const bool exr = format == ImageFormat::Exr;
  if (!exr && bits != 8 && bits != 16)
    throw InvalidInputError(
        "normal images are written with 8 or 16 bits (got " + std::to_string(bits) + ")", "bits");
  if (image.width <= 0 || image.height <= 0 || image.normals.size() != image.pixel_count() ||
      image.foreground.size() != image.pixel_count())
    throw InvalidInputError("the normal image's size does not match its pixels");
  const char* what = exr ? "the normal image (EXR)" : "the normal image";
  auto encoded = [&](std::size_t i) {
    return image.foreground[i] ? Eigen::Vector3f((image.normals[i].array() + 1.0f) * 0.5f)
                               : Eigen::Vector3f::Zero();
  };
  if (exr) {
    std::vector<float> rgba(4 * image.pixel_count());
    for (std::size_t i = 0; i < image.pixel_count(); ++i) {
      const Eigen::Vector3f e = encoded(i);
      rgba[4 * i] = e.x();
      rgba[4 * i + 1] = e.y();
      rgba[4 * i + 2] = e.z();
      rgba[4 * i + 3] = image.foreground[i] ? 1.0f : 0.0f;
    }
    detail::write_exr(out, image.width, image.height, {"R", "G", "B", "A"}, rgba, what);
    return;
  }
  // R, G, B, A of `bits` bits; alpha is the mask.
  const std::size_t n = image.pixel_count();
  const double scale = bits == 8 ? 255.0 : 65535.0;
  const auto quantise = [&](auto* rgba) {
    using T = std::remove_pointer_t<decltype(rgba)>;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3f e = encoded(i);
      const double px[4] = {e.x() * scale, e.y() * scale, e.z() * scale,
                            image.foreground[i] ? scale : 0.0};
      // Rounded half to even, as OpenCV's saturate_cast wrote them; NaN as 0.
      for (int k = 0; k < 4; ++k)
        rgba[4 * i + k] = static_cast<T>(std::lrint(px[k] > 0 ? std::min(px[k], scale) : 0.0));
    }
  };
  std::vector<std::uint8_t> rgba8(bits == 8 ? 4 * n : 0);
  std::vector<std::uint16_t> rgba16(bits == 16 ? 4 * n : 0);
  if (bits == 8)
    quantise(rgba8.data());
  else
    quantise(rgba16.data());
  const detail::ImageSamples samples =
      bits == 8 ? detail::packed_samples(image.width, image.height, 4, rgba8.data())
                : detail::packed_samples(image.width, image.height, 4, rgba16.data());
  detail::write_image(
      out, format == ImageFormat::Png ? detail::FileFormat::Png : detail::FileFormat::Tiff, samples,
      what);
}

void save_normal_image(const std::string& path, const NormalImage& image, int bits) {
  const ImageFormat format = image_format_of(path);
  // Checked before the temporary file is made.
  if (format != ImageFormat::Exr && bits != 8 && bits != 16)
    throw InvalidInputError(
        "normal images are written with 8 or 16 bits (got " + std::to_string(bits) + ")", "bits");
  detail::write_file_atomically(
      path, [&](std::ostream& out) { save_normal_image(out, image, format, bits); });
}

}  // namespace basrelief
