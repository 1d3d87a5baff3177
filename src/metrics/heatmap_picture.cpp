// The heat maps' pictures, in basrelief's OpenCV module (core/opencv_module.h): a small
// z-buffered rasteriser for a mesh coloured per vertex, and a colour bar with its numbers drawn
// beside the picture (OpenCV's Hershey font). heatmap.cpp checks the inputs and makes the scale.

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <ostream>

#include "basrelief/heatmap.h"
#include "core/cv_png.h"
#include "core/opencv_module.h"

namespace basrelief::detail {
namespace {

const std::array<std::array<std::uint8_t, 3>, 256>& turbo_table() {
  static const auto table = [] {
    std::array<std::array<std::uint8_t, 3>, 256> t{};
    turbo_rgb(t[0].data());
    return t;
  }();
  return table;
}

cv::Vec3b bgr(const std::array<std::uint8_t, 3>& rgb) { return {rgb[2], rgb[1], rgb[0]}; }

std::string label(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.4g", value);
  return text;
}

// The picture with a title above and the colour bar, its ticks and its numbers on the right.
cv::Mat with_colour_bar(const cv::Mat& picture, const ColourScale& scale,
                        const HeatmapOptions& options) {
  const int side = std::max(picture.cols, picture.rows);
  const double font = std::max(0.4, side / 1400.0);
  const int thick = std::max(1, side / 800);
  const int face = cv::FONT_HERSHEY_SIMPLEX;
  int baseline = 0;
  const cv::Size digit = cv::getTextSize("0", face, font, thick, &baseline);
  const int pad = std::max(8, side / 64);
  const int title_h = options.title.empty() ? pad : digit.height * 2 + pad;
  int label_w = 0;
  for (double t : scale.ticks)
    label_w = std::max(label_w, cv::getTextSize(label(t), face, font, thick, &baseline).width);
  if (!options.units.empty())
    label_w = std::max(label_w, cv::getTextSize(options.units, face, font, thick, &baseline).width);
  const int bar_w = std::max(12, side / 40);
  const int panel_w = pad + bar_w + pad / 2 + label_w + pad;
  const int height = title_h + picture.rows + pad + digit.height;
  cv::Mat canvas(height, picture.cols + panel_w, CV_8UC3, cv::Scalar(255, 255, 255));
  picture.copyTo(canvas(cv::Rect(0, title_h, picture.cols, picture.rows)));
  if (!options.title.empty()) {
    // A long title (file names, figures) is set smaller rather than cut at the right edge.
    const int room = canvas.cols - 2 * pad;
    const int wide = cv::getTextSize(options.title, face, font, thick, &baseline).width;
    const double title_font = wide > room ? font * room / wide : font;
    cv::putText(canvas, options.title, cv::Point(pad, title_h - pad / 2 - digit.height / 2), face,
                title_font, cv::Scalar(0, 0, 0), thick, cv::LINE_AA);
  }

  // The bar spans the picture's height less room for the half-height of the end labels.
  const int bar_x = picture.cols + pad;
  const int bar_top = title_h + digit.height;
  const int bar_bottom =
      title_h + picture.rows - digit.height - (options.units.empty() ? 0 : 2 * digit.height);
  const int bar_h = std::max(2, bar_bottom - bar_top);
  const auto& lut = turbo_table();
  for (int y = 0; y < bar_h; ++y) {
    // Top row = the highest colour, bottom row = the lowest.
    const int index = static_cast<int>(std::lround(255.0 * (bar_h - 1 - y) / (bar_h - 1)));
    cv::line(canvas, cv::Point(bar_x, bar_top + y), cv::Point(bar_x + bar_w - 1, bar_top + y),
             cv::Scalar(bgr(lut[static_cast<std::size_t>(index)])), 1);
  }
  cv::rectangle(canvas, cv::Rect(bar_x, bar_top, bar_w, bar_h), cv::Scalar(0, 0, 0), 1);
  const double span = scale.hi - scale.lo;
  for (double t : scale.ticks) {
    const double f = span > 0 ? (t - scale.lo) / span : 0;
    const int y = bar_top + static_cast<int>(std::lround((1 - f) * (bar_h - 1)));
    cv::line(canvas, cv::Point(bar_x + bar_w, y), cv::Point(bar_x + bar_w + pad / 3, y),
             cv::Scalar(0, 0, 0), thick);
    cv::putText(canvas, label(t), cv::Point(bar_x + bar_w + pad / 2, y + digit.height / 2), face,
                font, cv::Scalar(0, 0, 0), thick, cv::LINE_AA);
  }
  if (!options.units.empty())
    cv::putText(canvas, options.units, cv::Point(bar_x, bar_top + bar_h + 2 * digit.height), face,
                font, cv::Scalar(0, 0, 0), thick, cv::LINE_AA);
  return canvas;
}

}  // namespace

void write_mesh_heatmap_cv(std::ostream& out, const ReliefMesh& mesh,
                           const std::vector<double>& per_vertex, const ColourScale& scale,
                           const HeatmapOptions& options) {
  // Camera: looking along -d, with d turned from +z by the azimuth (around y) and the elevation.
  const double az = options.azimuth_deg * M_PI / 180, el = options.elevation_deg * M_PI / 180;
  const Eigen::Vector3d d(std::sin(az) * std::cos(el), std::sin(el), std::cos(az) * std::cos(el));
  Eigen::Vector3d right = Eigen::Vector3d::UnitY().cross(d);
  if (right.norm() < 1e-9) right = Eigen::Vector3d::UnitX();
  right.normalize();
  const Eigen::Vector3d up = d.cross(right);
  const Eigen::Index nv = mesh.vertices.rows();
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> cam(nv, 3);
  for (Eigen::Index v = 0; v < nv; ++v) {
    const Eigen::Vector3d p = mesh.vertices.row(v);
    cam.row(v) << p.dot(right), p.dot(up), p.dot(d);
  }
  const double u0 = cam.col(0).minCoeff(), u1 = cam.col(0).maxCoeff();
  const double v0 = cam.col(1).minCoeff(), v1 = cam.col(1).maxCoeff();
  const double extent = std::max(u1 - u0, v1 - v0);
  const int margin = std::max(2, options.size / 50);
  const double px = extent > 0 ? (options.size - 2 * margin) / extent : 1.0;
  const int w = std::max(1, static_cast<int>(std::ceil((u1 - u0) * px))) + 2 * margin;
  const int h = std::max(1, static_cast<int>(std::ceil((v1 - v0) * px))) + 2 * margin;
  cv::Mat picture(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  std::vector<double> depth(static_cast<std::size_t>(w) * h,
                            -std::numeric_limits<double>::infinity());
  const Eigen::Vector3d light = Eigen::Vector3d(-1, 1, 2).normalized();  // from the upper left
  const auto& lut = turbo_table();
  const double span = scale.hi - scale.lo;

  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    Eigen::Vector3d p[3];
    double value[3];
    for (int k = 0; k < 3; ++k) {
      const int v = mesh.triangles(f, k);
      p[k] = Eigen::Vector3d((cam(v, 0) - u0) * px + margin, (v1 - cam(v, 1)) * px + margin,
                             cam(v, 2));
      value[k] = std::isfinite(per_vertex[static_cast<std::size_t>(v)])
                     ? per_vertex[static_cast<std::size_t>(v)]
                     : scale.lo;
    }
    Eigen::Vector3d n = (cam.row(mesh.triangles(f, 1)) - cam.row(mesh.triangles(f, 0)))
                            .cross(cam.row(mesh.triangles(f, 2)) - cam.row(mesh.triangles(f, 0)))
                            .transpose();
    if (n.norm() == 0) continue;
    n.normalize();
    if (n.z() < 0) n = -n;  // light either side alike (a plaque seen from below)
    const double shade = 0.35 + 0.65 * std::max(0.0, n.dot(light));
    const double det = (p[1].x() - p[0].x()) * (p[2].y() - p[0].y()) -
                       (p[2].x() - p[0].x()) * (p[1].y() - p[0].y());
    if (det == 0) continue;
    const int x0 =
        std::max(0, static_cast<int>(std::floor(std::min({p[0].x(), p[1].x(), p[2].x()}))));
    const int x1 =
        std::min(w - 1, static_cast<int>(std::ceil(std::max({p[0].x(), p[1].x(), p[2].x()}))));
    const int y0 =
        std::max(0, static_cast<int>(std::floor(std::min({p[0].y(), p[1].y(), p[2].y()}))));
    const int y1 =
        std::min(h - 1, static_cast<int>(std::ceil(std::max({p[0].y(), p[1].y(), p[2].y()}))));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const double cx = x + 0.5, cy = y + 0.5;
        const double b1 =
            ((cx - p[0].x()) * (p[2].y() - p[0].y()) - (p[2].x() - p[0].x()) * (cy - p[0].y())) /
            det;
        const double b2 =
            ((p[1].x() - p[0].x()) * (cy - p[0].y()) - (cx - p[0].x()) * (p[1].y() - p[0].y())) /
            det;
        const double b0 = 1 - b1 - b2;
        if (b0 < -1e-9 || b1 < -1e-9 || b2 < -1e-9) continue;
        const double z = b0 * p[0].z() + b1 * p[1].z() + b2 * p[2].z();
        double& nearest = depth[static_cast<std::size_t>(y) * w + x];
        if (z <= nearest) continue;
        nearest = z;
        const double val = b0 * value[0] + b1 * value[1] + b2 * value[2];
        const double t = span > 0 ? std::clamp((val - scale.lo) / span, 0.0, 1.0) : 0.0;
        const auto& rgb = lut[static_cast<std::size_t>(std::lround(255.0 * t))];
        picture.at<cv::Vec3b>(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(rgb[2] * shade),
                                                cv::saturate_cast<uchar>(rgb[1] * shade),
                                                cv::saturate_cast<uchar>(rgb[0] * shade));
      }
  }
  write_png(out, with_colour_bar(picture, scale, options), "the heat map");
}

void write_pixel_heatmap_cv(std::ostream& out, int width, int height,
                            const std::vector<float>& values, const ColourScale& scale,
                            const HeatmapOptions& options) {
  cv::Mat field(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c) {
      const float v = values[static_cast<std::size_t>(r) * width + c];
      if (std::isfinite(v)) field.at<cv::Vec3b>(r, c) = bgr(heat_colour(v, scale));
    }
  const double factor = static_cast<double>(options.size) / std::max(width, height);
  cv::Mat picture;
  cv::resize(field, picture,
             cv::Size(std::max(1, static_cast<int>(std::lround(width * factor))),
                      std::max(1, static_cast<int>(std::lround(height * factor)))),
             0, 0, cv::INTER_NEAREST);
  write_png(out, with_colour_bar(picture, scale, options), "the heat map");
}

}  // namespace basrelief::detail
