#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <ostream>

#include "basrelief/export.h"
#include "basrelief/geometry.h"
#include "core/atomic_file.h"

namespace basrelief {

namespace {

void write_png(const std::string& path, const cv::Mat& image) {
  std::vector<uchar> buf;
  if (!cv::imencode(".png", image, buf)) throw IOError("cannot encode '" + path + "'");
  detail::write_file_atomically(path, [&](std::ostream& out) {
    out.write(reinterpret_cast<const char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
  });
}

void require_png(const std::string& path) {
  if (detail::lower_extension(path) != ".png")
    throw InvalidInputError("cannot write '" + path + "': images are written as .png");
}

}  // namespace

double write_heightmap(const std::string& path, const ReliefMesh& relief, int width, int height) {
  require_png(path);
  const std::vector<double> z = sample_heights_at_pixels(relief, width, height, 0.0);
  const double top = std::max(0.0, *std::max_element(z.begin(), z.end()));
  cv::Mat image(height, width, CV_16UC1);
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c) {
      const double v =
          top > 0 ? std::clamp(z[static_cast<std::size_t>(r) * width + c] / top, 0.0, 1.0) : 0.0;
      image.at<std::uint16_t>(r, c) = static_cast<std::uint16_t>(std::lround(v * 65535.0));
    }
  write_png(path, image);
  return top;
}

void write_shaded_preview(const std::string& path, const ReliefMesh& relief, int width, int height,
                          double exaggeration) {
  require_png(path);
  const std::vector<double> z = sample_heights_at_pixels(relief, width, height, 0.0);
  const Eigen::Vector3d light = Eigen::Vector3d(-1.0, 1.0, 1.5).normalized();
  cv::Mat image(height, width, CV_8UC1);
  auto at = [&](int c, int r) {
    c = std::clamp(c, 0, width - 1);
    r = std::clamp(r, 0, height - 1);
    return exaggeration * z[static_cast<std::size_t>(r) * width + c];
  };
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c) {
      // Central differences; y is up, so the row above is +y.
      const double dx = 0.5 * (at(c + 1, r) - at(c - 1, r));
      const double dy = 0.5 * (at(c, r - 1) - at(c, r + 1));
      const Eigen::Vector3d n = Eigen::Vector3d(-dx, -dy, 1.0).normalized();
      const double shade = 0.15 + 0.85 * std::max(0.0, n.dot(light));
      image.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(std::lround(255.0 * shade));
    }
  write_png(path, image);
}

void write_mesh_preview(const std::string& path, const ReliefMesh& mesh,
                        const RenderOptions& view) {
  require_png(path);
  const RenderedModel rendered = render_model(mesh, view);
  const NormalImage& image = rendered.image;
  const Eigen::Vector3f light = Eigen::Vector3f(-1.0f, 1.0f, 1.5f).normalized();
  cv::Mat picture(image.height, image.width, CV_8UC1);
  for (int r = 0; r < image.height; ++r)
    for (int c = 0; c < image.width; ++c) {
      const std::size_t i = image.index(c, r);
      const float shade =
          image.foreground[i] ? 0.12f + 0.88f * std::max(0.0f, image.normals[i].dot(light)) : 1.0f;
      picture.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(std::lround(255.0f * shade));
    }
  write_png(path, picture);
}

}  // namespace basrelief
