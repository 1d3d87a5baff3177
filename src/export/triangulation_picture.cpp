// The triangulation picture's drawing, in basrelief's OpenCV module (core/opencv_module.h): the
// mesh's edges anti-aliased over the faded normal image, enlarged.

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <ostream>

#include "core/cv_png.h"
#include "core/opencv_module.h"

namespace basrelief::detail {

void write_triangulation_picture_cv(std::ostream& out, const NormalImage& image,
                                    const PlanarMesh& mesh) {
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
  write_png(out, picture, "the triangulation picture");
}

}  // namespace basrelief::detail
