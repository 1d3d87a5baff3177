// Depth images: grey values (8/16-bit, float) to heights in pixels, with their background.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "basrelief/io.h"
#include "core/image_codec.h"
#include "io/background.h"
#include "io/image_input.h"

namespace basrelief {

namespace {

using detail::DecodedImage;
using detail::SampleView;

bool same(float a, float b) { return a == b || (std::isnan(a) && std::isnan(b)); }

std::string format_value(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

// The grey value and alpha of every pixel, read straight from the samples; the values as the
// background rule takes them (a copy of them cost 1.3 ms at 1024 px).
struct GreyValues {
  std::vector<detail::Pixel<1>> value;
  std::vector<float> alpha;  // empty without an alpha channel; in [0, 1]
};

GreyValues read_grey(const SampleView& px, const std::string& name) {
  const int ch = px.channels, w = px.width, h = px.height;
  const std::size_t n = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  GreyValues out;
  out.value.resize(n);
  const bool has_alpha = ch == 2 || ch == 4;
  if (has_alpha) out.alpha.resize(n);
  const int alpha_channel = ch == 2 ? 1 : 3;
  auto read = [&](auto sample, float alpha_scale) {
    using T = decltype(sample);
    for (int r = 0; r < h; ++r) {
      const T* row = reinterpret_cast<const T*>(static_cast<const char*>(px.data) +
                                                static_cast<std::size_t>(r) * px.row_bytes);
      for (int c = 0; c < w; ++c) {
        const T* p = row + static_cast<std::ptrdiff_t>(c) * ch;
        const std::size_t i = static_cast<std::size_t>(r) * w + c;
        const float v = static_cast<float>(p[0]);
        if (ch >= 3 && !(same(v, static_cast<float>(p[1])) && same(v, static_cast<float>(p[2]))))
          throw InvalidInputError(name + " has colour (R, G and B differ at pixel " +
                                  std::to_string(c) + ", " + std::to_string(r) +
                                  "): a depth image is grey");
        out.value[i] = {v};
        if (has_alpha) out.alpha[i] = static_cast<float>(p[alpha_channel]) * alpha_scale;
      }
    }
  };
  switch (px.type) {
    case SampleType::UInt8:
      read(std::uint8_t{}, 1.0f / 255.0f);
      break;
    case SampleType::UInt16:
      read(std::uint16_t{}, 1.0f / 65535.0f);
      break;
    case SampleType::Float32:
      read(float{}, 1.0f);
      break;
    case SampleType::Float64:
      read(double{}, 1.0f);
      break;
  }
  return out;
}

DepthImage build_depth_image(const SampleView& px, const std::string& name,
                             const DepthLoadOptions& options, DepthLoadReport& rep) {
  const int ch = px.channels;
  if (rep.channels == 0) rep.channels = ch;
  if (ch < 1 || ch > 4)
    throw InvalidInputError(name + " has " + std::to_string(ch) +
                            " channels; a depth image has 1 (grey) or 2 (grey + alpha)");
  if (detail::exceeds(px.width, px.height, options.max_pixels))
    throw InvalidInputError(detail::too_many_pixels(name, px.width, px.height, options.max_pixels),
                            "max_pixels");
  if (px.width < 2 || px.height < 2)
    throw InvalidInputError(name + " is smaller than 2 x 2 pixels");
  if (!(std::isfinite(options.depth_scale) && options.depth_scale >= 0 &&
        options.depth_scale < 1e30))
    throw InvalidInputError("the depth scale must be a number > 0 (or 0 for automatic)",
                            "depth_scale");

  const int w = px.width, h = px.height;
  const bool is_float = px.type == SampleType::Float32 || px.type == SampleType::Float64;
  rep.bits = px.type == SampleType::UInt8     ? 8
             : px.type == SampleType::UInt16  ? 16
             : px.type == SampleType::Float32 ? 32
                                              : 64;
  GreyValues grey = read_grey(px, name);
  const std::vector<detail::Pixel<1>>& pixels = grey.value;
  const std::size_t n = pixels.size();
  const auto value = [&](std::size_t i) { return pixels[i][0]; };
  // Integer samples are finite: only floats need the pass.
  for (std::size_t i = 0; i < (is_float ? n : 0); ++i) {
    if (std::isinf(value(i)))
      throw InvalidInputError(name + " has infinite values (pixel " + std::to_string(i % w) + ", " +
                              std::to_string(i / w) + ")");
    if (!grey.alpha.empty() && !std::isfinite(grey.alpha[i]))
      throw InvalidInputError(name + " has a NaN or infinite alpha (pixel " +
                              std::to_string(i % w) + ", " + std::to_string(i / w) + ")");
    if (std::isnan(value(i))) ++rep.nan_pixels;
  }

  DepthImage image;
  image.width = w;
  image.height = h;
  const Background& asked = options.background;
  if (asked.mode == BackgroundMode::Colour &&
      !(asked.colour[0] == asked.colour[1] && asked.colour[0] == asked.colour[2]))
    throw InvalidInputError(
        "a depth image's background colour is grey (R = G = B), not " + background_name(asked),
        "background");
  const double unit = rep.bits == 8 ? 1.0 / 255.0 : rep.bits == 16 ? 1.0 / 65535.0 : 1.0;
  detail::BackgroundDecision bg =
      detail::decide_background(pixels, w, h,
                                {asked, detail::mask_source(options), grey.alpha,
                                 rep.nan_pixels > 0, unit, 1.0, "the depth image", !is_float});
  image.foreground = std::move(bg.foreground);
  rep.background_from = std::move(bg.from);
  rep.background_decision = std::move(bg.decision);
  for (std::string& warning : bg.warnings) rep.warnings.push_back(std::move(warning));
  // The rule's value and a given colour are the ground (height 0); but a distance pass's
  // background is the far plane (1e10 in Blender's), not a floor: there the object's farthest
  // point is the ground.
  const bool ground_from_rule = !bg.colour.empty() && !px.distance;
  const double constant = ground_from_rule ? bg.colour[0] / unit : 0.0;
  // NaN holds no height: background whatever else says.
  for (std::size_t i = 0; i < (rep.nan_pixels > 0 ? n : 0); ++i)
    if (std::isnan(value(i))) image.foreground[i] = 0;

  rep.background_pixels = static_cast<std::size_t>(
      std::count(image.foreground.begin(), image.foreground.end(), std::uint8_t{0}));
  // In locals: kept in the report, every step waited for the last one's store (3 ms at 1024 px).
  float lowest = std::numeric_limits<float>::infinity(), highest = -lowest;
  std::size_t object = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!image.foreground[i]) continue;
    ++object;
    lowest = std::min(lowest, value(i));
    highest = std::max(highest, value(i));
  }
  rep.foreground_pixels = object;
  const double lo = lowest, hi = highest;
  if (rep.foreground_pixels == 0)
    throw InvalidInputError(name + " has no foreground: every pixel is background (" +
                            rep.background_decision + ")");

  // OpenEXR's Z is a distance (larger = farther): read inverted, and as it is when asked to invert.
  rep.distance_channel = px.distance;
  const bool invert = options.invert != px.distance;
  const double sign = invert ? -1.0 : 1.0;
  const double half_side = 0.5 * std::max(w, h);
  double scale = options.depth_scale;
  if (scale > 0) {
    rep.depth_scale_from = "given";
  } else if (!is_float) {
    const double steps = rep.bits == 8 ? 255.0 : 65535.0;
    scale = half_side / steps;
    rep.depth_scale_from = "automatic: the " + std::to_string(rep.bits) + "-bit range (" +
                           format_value(steps) + " steps) is half the longer side, " +
                           format_value(half_side) + " px";
  } else if (lo >= 0 && hi <= 1) {
    scale = half_side;
    rep.depth_scale_from =
        "automatic: float values in [0, 1] (a normalised map); 1.0 is half the "
        "longer side, " +
        format_value(half_side) + " px";
  } else {
    scale = 1.0;
    rep.depth_scale_from = "automatic: float values are pixels";
  }
  rep.depth_scale = scale;
  rep.value_min = invert ? -hi : lo;
  rep.value_max = invert ? -lo : hi;
  rep.ground = ground_from_rule ? sign * constant : rep.value_min;

  image.heights.assign(n, 0.0f);
  std::size_t below = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!image.foreground[i]) continue;
    const double z = (sign * value(i) - rep.ground) * scale;
    if (!(std::abs(z) < 1e30))
      throw InvalidInputError(name + "'s heights are too large (" + format_value(z) +
                                  " px at pixel " + std::to_string(i % w) + ", " +
                                  std::to_string(i / w) + ")",
                              "depth_scale");
    image.heights[i] = static_cast<float>(z);
    if (z < 0) ++below;
  }
  if (2 * below > rep.foreground_pixels)
    rep.warnings.push_back(
        "most of the object lies below its background (value " + format_value(rep.ground) +
        "): larger values are read as nearer; is the image inverted (a distance image)?");
  return image;
}

DepthImage decode_depth_bytes(const std::uint8_t* data, std::size_t size, const std::string& name,
                              const DepthLoadOptions& options, DepthLoadReport* report) {
  DepthLoadReport local;
  DepthLoadReport& rep = report ? *report : local;
  rep = DepthLoadReport{};
  detail::check_mask_given_once(options);
  if (data == nullptr || size == 0) throw IOError("cannot read " + name + ": no bytes");
  const detail::ImageHeader header = detail::read_image_header(data, size, name);
  if (detail::exceeds(header.width, header.height, options.max_pixels))
    throw InvalidInputError(
        detail::too_many_pixels(name, header.width, header.height, options.max_pixels),
        "max_pixels");
  const DecodedImage decoded = detail::decode_image(data, size, name, false, options.max_pixels);
  const SampleView view = detail::view_of(decoded);
  return build_depth_image(view, name, options, rep);
}

// True when every pixel of a 3- or 4-channel image has R = G = B.
bool grey_colour(const DecodedImage& d) {
  if (d.channels < 3) return true;
  auto all_equal = [&](auto sample) {
    using T = decltype(sample);
    for (int r = 0; r < d.height; ++r) {
      const T* row = reinterpret_cast<const T*>(static_cast<const char*>(d.data) +
                                                static_cast<std::size_t>(r) * d.row_bytes);
      for (int c = 0; c < d.width; ++c) {
        const T* p = row + static_cast<std::ptrdiff_t>(c) * d.channels;
        if (!(same(static_cast<float>(p[0]), static_cast<float>(p[1])) &&
              same(static_cast<float>(p[0]), static_cast<float>(p[2]))))
          return false;
      }
    }
    return true;
  };
  switch (d.depth) {
    case detail::SampleDepth::U8:
      return all_equal(std::uint8_t{});
    case detail::SampleDepth::U16:
      return all_equal(std::uint16_t{});
    case detail::SampleDepth::F32:
      return all_equal(float{});
    case detail::SampleDepth::F64:
      break;
  }
  return all_equal(double{});
}

ImageKind kind_of_bytes(const std::uint8_t* data, std::size_t size, const std::string& name,
                        std::size_t max_pixels) {
  if (data == nullptr || size == 0) throw IOError("cannot read " + name + ": no bytes");
  const detail::ImageHeader header = detail::read_image_header(data, size, name);
  if (header.png_colour_type == 0 || header.png_colour_type == 4) return ImageKind::Depth;
  if (detail::exceeds(header.width, header.height, max_pixels))
    throw InvalidInputError(detail::too_many_pixels(name, header.width, header.height, max_pixels),
                            "max_pixels");
  const DecodedImage decoded = detail::decode_image(data, size, name, false, max_pixels);
  return grey_colour(decoded) ? ImageKind::Depth : ImageKind::Normals;
}

}  // namespace

DepthImage load_depth_image(const std::string& path, const DepthLoadOptions& options,
                            DepthLoadReport* report) {
  const std::string name = "'" + path + "'";
  detail::check_mask_given_once(options);
  const std::vector<std::uint8_t> bytes = detail::read_file_bytes(path, name);
  return decode_depth_bytes(bytes.data(), bytes.size(), name, options, report);
}

DepthImage decode_depth_image(const std::uint8_t* data, std::size_t size,
                              const DepthLoadOptions& options, DepthLoadReport* report) {
  return decode_depth_bytes(data, size, "the image", options, report);
}

DepthImage depth_image_from_samples(const PixelSamples& samples, const DepthLoadOptions& options,
                                    DepthLoadReport* report) {
  DepthLoadReport local;
  DepthLoadReport& rep = report ? *report : local;
  rep = DepthLoadReport{};
  detail::check_mask_given_once(options);
  const std::string name = "the image";
  detail::require_sample_grid(samples, name);
  if (samples.channels < 1 || samples.channels > 4)
    throw InvalidInputError(name + " has " + std::to_string(samples.channels) +
                            " channels; a depth image has 1 (grey) or 2 (grey + alpha)");
  detail::SampleView view = detail::checked_sample_view(samples, name, options.max_pixels);
  view.encoding = FloatEncoding::Auto;
  return build_depth_image(view, name, options, rep);
}

ImageFile::ImageFile(const std::string& path, std::size_t max_pixels)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.name = "'" + path + "'";
  const std::vector<std::uint8_t> bytes = detail::read_file_bytes(path, m.name);
  if (bytes.empty()) throw IOError("cannot read " + m.name + ": no bytes");
  m.header = detail::read_image_header(bytes.data(), bytes.size(), m.name);
  if (detail::exceeds(m.header.width, m.header.height, max_pixels))
    throw InvalidInputError(
        detail::too_many_pixels(m.name, m.header.width, m.header.height, max_pixels), "max_pixels");
  m.decoded = detail::decode_image(bytes.data(), bytes.size(), m.name, false, max_pixels);
}

ImageFile::~ImageFile() = default;
ImageFile::ImageFile(ImageFile&&) noexcept = default;
ImageFile& ImageFile::operator=(ImageFile&&) noexcept = default;

ImageKind ImageFile::kind() const {
  const int colour_type = impl_->header.png_colour_type;
  if (colour_type == 0 || colour_type == 4) return ImageKind::Depth;
  return grey_colour(impl_->decoded) ? ImageKind::Depth : ImageKind::Normals;
}

DepthImage ImageFile::depth_image(const DepthLoadOptions& options, DepthLoadReport* report) const {
  DepthLoadReport local;
  DepthLoadReport& rep = report ? *report : local;
  rep = DepthLoadReport{};
  detail::check_mask_given_once(options);
  const detail::ImageHeader& header = impl_->header;
  if (detail::exceeds(header.width, header.height, options.max_pixels))
    throw InvalidInputError(
        detail::too_many_pixels(impl_->name, header.width, header.height, options.max_pixels),
        "max_pixels");
  return build_depth_image(detail::view_of(impl_->decoded), impl_->name, options, rep);
}

ImageKind image_kind(const std::uint8_t* data, std::size_t size, std::size_t max_pixels) {
  return kind_of_bytes(data, size, "the image", max_pixels);
}

ImageKind image_kind(const std::string& path, std::size_t max_pixels) {
  const std::string name = "'" + path + "'";
  const std::vector<std::uint8_t> bytes = detail::read_file_bytes(path, name);
  return kind_of_bytes(bytes.data(), bytes.size(), name, max_pixels);
}

}  // namespace basrelief
