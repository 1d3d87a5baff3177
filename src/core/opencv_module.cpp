// basrelief's OpenCV module (libbasrelief_cv): the OpenCV calls of the stages that need them, on
// the callers' buffers (core/opencv_module.h says why they live in a library of their own).

#include "core/opencv_module.h"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace basrelief::detail {
namespace {

// OpenCV writes into a matching destination without reallocating it; checked, since a
// reallocated one would leave the caller's buffer unwritten.
void require_in_place(const cv::Mat& m, const void* buffer, const char* what) {
  if (m.data != static_cast<const uchar*>(buffer))
    throw std::logic_error(std::string(what) + " reallocated its output");
}

void sobel(const float* plane, int rows, int cols, float* dx, float* dy) {
  const cv::Mat in(rows, cols, CV_32F, const_cast<float*>(plane));
  cv::Mat x(rows, cols, CV_32F, dx), y(rows, cols, CV_32F, dy);
  cv::Sobel(in, x, CV_32F, 1, 0, 3, 1, 0, cv::BORDER_REPLICATE);
  cv::Sobel(in, y, CV_32F, 0, 1, 3, 1, 0, cv::BORDER_REPLICATE);
  require_in_place(x, dx, "cv::Sobel");
  require_in_place(y, dy, "cv::Sobel");
}

void canny(const std::int16_t* gx, const std::int16_t* gy, int rows, int cols, double low,
           double high, std::uint8_t* edges) {
  const cv::Mat x(rows, cols, CV_16S, const_cast<std::int16_t*>(gx)),
      y(rows, cols, CV_16S, const_cast<std::int16_t*>(gy));
  cv::Mat out(rows, cols, CV_8U, edges);
  cv::Canny(x, y, out, low, high, true);
  require_in_place(out, edges, "cv::Canny");
}

void distance(const std::uint8_t* mask, int rows, int cols, float* out) {
  const cv::Mat in(rows, cols, CV_8U, const_cast<std::uint8_t*>(mask));
  cv::Mat d(rows, cols, CV_32F, out);
  cv::distanceTransform(in, d, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  require_in_place(d, out, "cv::distanceTransform");
}

void gaussian_blur(const float* plane, int rows, int cols, double sigma, float* blurred) {
  const cv::Mat in(rows, cols, CV_32F, const_cast<float*>(plane));
  cv::Mat out(rows, cols, CV_32F, blurred);
  cv::GaussianBlur(in, out, cv::Size(0, 0), sigma, sigma, cv::BORDER_REPLICATE);
  require_in_place(out, blurred, "cv::GaussianBlur");
}

}  // namespace

void turbo_rgb(std::uint8_t* rgb) {
  cv::Mat ramp(1, 256, CV_8UC1), bgr;
  for (int i = 0; i < 256; ++i) ramp.at<uchar>(0, i) = static_cast<uchar>(i);
  cv::applyColorMap(ramp, bgr, cv::COLORMAP_TURBO);
  for (int i = 0; i < 256; ++i) {
    const cv::Vec3b c = bgr.at<cv::Vec3b>(0, i);
    rgb[3 * i] = c[2];
    rgb[3 * i + 1] = c[1];
    rgb[3 * i + 2] = c[0];
  }
}

}  // namespace basrelief::detail

extern "C" __attribute__((visibility("default"))) const basrelief::detail::OpencvOps*
basrelief_opencv_ops_v1() {
  namespace d = basrelief::detail;
  static const d::OpencvOps ops{d::sobel,
                                d::canny,
                                d::distance,
                                d::gaussian_blur,
                                d::turbo_rgb,
                                d::write_triangulation_picture_cv,
                                d::write_mesh_heatmap_cv,
                                d::write_pixel_heatmap_cv};
  return &ops;
}
