#include <algorithm>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <ostream>

#include "basrelief/export.h"
#include "core/atomic_file.h"
#include "core/cv_png.h"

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

}  // namespace

void write_triangulation_picture(std::ostream& out, const NormalImage& image,
                                 const PlanarMesh& mesh) {
  require_pixels(image.width, image.height, image.normals.size(), "the normal image");
  require_pixels(image.width, image.height, image.foreground.size(), "the normal image's mask");
  if (mesh.fixed.size() != static_cast<std::size_t>(mesh.vertices.rows()) ||
      (mesh.triangles.size() > 0 &&
       (mesh.triangles.minCoeff() < 0 || mesh.triangles.maxCoeff() >= mesh.vertices.rows())))
    throw InvalidInputError("the planar mesh's indices or flags do not match its vertices");
  // Drawn enlarged so that triangles of a pixel or two stay visible.
  const int scale = std::clamp(2048 / std::max(image.width, image.height), 1, 4);
  cv::Mat base(image.height, image.width, CV_8UC3);
  for (int r = 0; r < image.height; ++r)
    for (int c = 0; c < image.width; ++c) {
      const std::size_t i = image.index(c, r);
      const Eigen::Vector3f e = image.foreground[i]
                                    ? Eigen::Vector3f((image.normals[i].array() + 1) * 0.5f)
                                    : Eigen::Vector3f(1, 1, 1);
      // Faded so the edges stand out.
      base.at<cv::Vec3b>(r, c) = cv::Vec3b(cv::saturate_cast<uchar>(255 * (0.5 + 0.5 * e.z())),
                                           cv::saturate_cast<uchar>(255 * (0.5 + 0.5 * e.y())),
                                           cv::saturate_cast<uchar>(255 * (0.5 + 0.5 * e.x())));
    }
  cv::Mat picture;
  cv::resize(base, picture, cv::Size(), scale, scale, cv::INTER_NEAREST);
  // Sub-pixel line positions (4 fractional bits) so that the drawing matches the mesh.
  auto to_image = [&](int v) {
    const double x = mesh.vertices(v, 0) * scale - 0.5,
                 y = (image.height - mesh.vertices(v, 1)) * scale - 0.5;
    return cv::Point(static_cast<int>(std::lround(x * 16)), static_cast<int>(std::lround(y * 16)));
  };
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.triangles(f, k), b = mesh.triangles(f, (k + 1) % 3);
      const bool object =
          !mesh.fixed[static_cast<std::size_t>(a)] || !mesh.fixed[static_cast<std::size_t>(b)];
      cv::line(picture, to_image(a), to_image(b),
               object ? cv::Scalar(60, 30, 30) : cv::Scalar(170, 170, 170), 1, cv::LINE_AA, 4);
    }
  detail::write_png(out, picture, "the triangulation picture");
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
  cv::Mat picture(height, width, CV_8UC1);
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c)
      picture.at<uchar>(r, c) = mask[static_cast<std::size_t>(r) * width + c] ? 0 : 255;
  detail::write_png(out, picture, "the mask picture");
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
  cv::Mat picture(height, width, CV_8UC1);
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c)
      picture.at<uchar>(r, c) = cv::saturate_cast<uchar>(
          255.0f *
          (1.0f - std::clamp(values[static_cast<std::size_t>(r) * width + c], 0.0f, 1.0f)));
  detail::write_png(out, picture, "the field picture");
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
    detail::write_exr(out, width, height, {"Y"}, depth, "the depth image");
    return;
  }
  if (format != ImageFormat::Png) throw InvalidInputError("depth images are written as PNG or EXR");
  float top = 0;
  for (std::size_t i = 0; i < depth.size(); ++i)
    if (mask[i]) top = std::max(top, depth[i]);
  cv::Mat picture(height, width, CV_16UC1);
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c) {
      const std::size_t i = static_cast<std::size_t>(r) * width + c;
      picture.at<std::uint16_t>(r, c) =
          mask[i] && top > 0 ? cv::saturate_cast<std::uint16_t>(65535.0 * depth[i] / top) : 0;
    }
  detail::write_png(out, picture, "the depth image");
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
