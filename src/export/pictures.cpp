#include <algorithm>
#include <cmath>
#include <limits>
#include <ostream>

#include "basrelief/export.h"
#include "core/atomic_file.h"
#include "core/image_codec.h"
#include "core/opencv_module.h"

namespace basrelief {

namespace {

void require_png(const std::string& path) {
  if (detail::lower_extension(path) != ".png")
    throw InvalidInputError("cannot write '" + path + "': pictures are written as .png");
}

// Per-pixel arrays must hold width * height values: a shorter one would be read past its end.
void require_pixels(int width, int height, std::size_t values, const char* what) {
  if (width < 1 || height < 1 ||
      values != static_cast<std::size_t>(width) * static_cast<std::size_t>(height))
    throw InvalidInputError(std::string(what) + " has " + std::to_string(values) + " values for " +
                            std::to_string(width) + " x " + std::to_string(height) + " pixels");
}

// A one-channel picture of 8 or 16 bits as a PNG.
template <class Sample>
void write_grey_png(std::ostream& out, int width, int height, const std::vector<Sample>& values,
                    const std::string& what) {
  detail::ImageSamples samples;
  samples.width = width;
  samples.height = height;
  samples.channels = 1;
  samples.depth = sizeof(Sample) == 2 ? detail::SampleDepth::U16 : detail::SampleDepth::U8;
  samples.data = values.data();
  samples.row_bytes = static_cast<std::size_t>(width) * sizeof(Sample);
  detail::write_image(out, detail::FileFormat::Png, samples, what);
}

// OpenCV's saturate_cast to an unsigned integer type: rounded to nearest, ties to even, clamped
// (the pictures' values, as they were when OpenCV drew them).
template <class Sample>
Sample saturate(double v) {
  return static_cast<Sample>(
      std::clamp<long>(std::lrint(v), 0, std::numeric_limits<Sample>::max()));
}

}  // namespace

void write_triangulation_picture(std::ostream& out, const NormalImage& image,
                                 const PlanarMesh& mesh) {
  require_pixels(image.width, image.height, image.normals.size(), "the normal image");
  require_pixels(image.width, image.height, image.foreground.size(), "the normal image's mask");
  if (mesh.fixed.size() != static_cast<std::size_t>(mesh.vertices.rows()) ||
      (mesh.triangles.size() > 0 &&
       (mesh.triangles.minCoeff() < 0 || mesh.triangles.maxCoeff() >= mesh.vertices.rows())))
    throw InvalidInputError("the planar mesh's indices or flags do not match its vertices");
  detail::opencv_ops("draw the triangulation picture")
      .write_triangulation_picture(out, image, mesh);
}

void write_triangulation_picture(const std::string& path, const NormalImage& image,
                                 const PlanarMesh& mesh) {
  require_png(path);
  detail::write_file_atomically(
      path, [&](std::ostream& out) { write_triangulation_picture(out, image, mesh); });
}

void write_mask_picture(std::ostream& out, int width, int height,
                        const std::vector<std::uint8_t>& mask) {
  require_pixels(width, height, mask.size(), "the mask");
  std::vector<std::uint8_t> picture(mask.size());
  for (std::size_t i = 0; i < mask.size(); ++i) picture[i] = mask[i] ? 0 : 255;
  write_grey_png(out, width, height, picture, "the mask picture");
}

void write_mask_picture(const std::string& path, int width, int height,
                        const std::vector<std::uint8_t>& mask) {
  require_png(path);
  detail::write_file_atomically(
      path, [&](std::ostream& out) { write_mask_picture(out, width, height, mask); });
}

void write_field_picture(std::ostream& out, int width, int height,
                         const std::vector<float>& values) {
  require_pixels(width, height, values.size(), "the field");
  std::vector<std::uint8_t> picture(values.size());
  for (std::size_t i = 0; i < values.size(); ++i)
    picture[i] = saturate<std::uint8_t>(255.0f * (1.0f - std::clamp(values[i], 0.0f, 1.0f)));
  write_grey_png(out, width, height, picture, "the field picture");
}

void write_field_picture(const std::string& path, int width, int height,
                         const std::vector<float>& values) {
  require_png(path);
  detail::write_file_atomically(
      path, [&](std::ostream& out) { write_field_picture(out, width, height, values); });
}

void write_depth_image(std::ostream& out, int width, int height, const std::vector<float>& depth,
                       const std::vector<std::uint8_t>& mask, ImageFormat format) {
  require_pixels(width, height, depth.size(), "the depth image");
  require_pixels(width, height, mask.size(), "the depth image's mask");
  if (format == ImageFormat::Exr) {
    // NaN marks the background, so that the object's farthest point (at 0) stays apart from it.
    std::vector<float> values(depth);
    for (std::size_t i = 0; i < values.size(); ++i)
      if (!mask[i]) values[i] = std::numeric_limits<float>::quiet_NaN();
    detail::write_exr(out, width, height, {"Y"}, values, "the depth image");
    return;
  }
  if (format != ImageFormat::Png) throw InvalidInputError("depth images are written as PNG or EXR");
  // The object's values from 1 (its farthest point) to 65535 (its nearest), so that 0 is the
  // background alone and a reader finds it by value.
  float low = std::numeric_limits<float>::infinity(), top = -low;
  for (std::size_t i = 0; i < depth.size(); ++i)
    if (mask[i] && std::isfinite(depth[i])) {
      low = std::min(low, depth[i]);
      top = std::max(top, depth[i]);
    }
  const double range = top > low ? static_cast<double>(top) - low : 0.0;
  std::vector<std::uint16_t> picture(depth.size());
  for (std::size_t i = 0; i < depth.size(); ++i) {
    const double t = range > 0 && std::isfinite(depth[i]) ? (depth[i] - low) / range : 1.0;
    picture[i] = mask[i] ? saturate<std::uint16_t>(1.0 + 65534.0 * t) : 0;
  }
  write_grey_png(out, width, height, picture, "the depth image");
}

void write_depth_image(const std::string& path, int width, int height,
                       const std::vector<float>& depth, const std::vector<std::uint8_t>& mask) {
  const std::string ext = detail::lower_extension(path);
  if (ext != ".png" && ext != ".exr")
    throw InvalidInputError("cannot write '" + path +
                            "': depth images are written as .png or .exr");
  const ImageFormat format = ext == ".exr" ? ImageFormat::Exr : ImageFormat::Png;
  detail::write_file_atomically(
      path, [&](std::ostream& out) { write_depth_image(out, width, height, depth, mask, format); });
}

}  // namespace basrelief
