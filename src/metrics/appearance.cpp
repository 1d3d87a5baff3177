// The appearance error: how well a relief's surface reproduces the normals it was made from, and
// getting a written relief back into the pixel frame where that is measured.
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>

#include "basrelief/metrics.h"

namespace basrelief {

namespace {

// What the facets over one pixel's square add up to, weighted by the area (in the image plane)
// each covers there.
struct PixelCover {
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();    // sum of area * unit normal
  Eigen::Vector2d gradient = Eigen::Vector2d::Zero();  // sum of area * grad z
  double area = 0;
};

struct Point2 {
  double c[2];  // x, y
};
using Polygon = std::array<Point2, 10>;  // a triangle clipped by 4 lines has <= 7 points

// Keeps the part of `in` (n points) where sign * (p[axis] - bound) >= 0 (Sutherland-Hodgman).
int clip(const Polygon& in, int n, int axis, double bound, double sign, Polygon& out) {
  int m = 0;
  for (int i = 0; i < n; ++i) {
    const Point2& a = in[i];
    const Point2& b = in[(i + 1) % n];
    const double da = sign * (a.c[axis] - bound), db = sign * (b.c[axis] - bound);
    if (da >= 0) out[m++] = a;
    if ((da >= 0) != (db >= 0)) {
      const double t = da / (da - db);
      out[m++] = {{a.c[0] + (b.c[0] - a.c[0]) * t, a.c[1] + (b.c[1] - a.c[1]) * t}};
    }
  }
  return m;
}

double area_of(const Polygon& p, int n) {
  double twice = 0;
  for (int i = 0; i < n; ++i) {
    const Point2& a = p[i];
    const Point2& b = p[(i + 1) % n];
    twice += a.c[0] * b.c[1] - b.c[0] * a.c[1];
  }
  return 0.5 * std::abs(twice);
}

// Every facet's unit normal and gradient spread over the pixel squares it overlaps. Pixel
// (col, row) is the square [col, col + 1] x [height - row - 1, height - row].
std::vector<PixelCover> cover_pixels(const ReliefMesh& relief, int width, int height) {
  std::vector<PixelCover> cover(static_cast<std::size_t>(width) * height);
  for (Eigen::Index f = 0; f < relief.triangles.rows(); ++f) {
    const Eigen::Vector3d a = relief.vertices.row(relief.triangles(f, 0));
    const Eigen::Vector3d b = relief.vertices.row(relief.triangles(f, 1));
    const Eigen::Vector3d c = relief.vertices.row(relief.triangles(f, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a);
    // Facets seen from below or edge-on are no part of a height field's surface.
    if (!(n.z() > 0) || !n.allFinite()) continue;
    const Eigen::Vector3d unit = n.normalized();
    const Eigen::Vector2d gradient(-n.x() / n.z(), -n.y() / n.z());
    const double min_x = std::min({a.x(), b.x(), c.x()}), max_x = std::max({a.x(), b.x(), c.x()});
    const double min_y = std::min({a.y(), b.y(), c.y()}), max_y = std::max({a.y(), b.y(), c.y()});
    const int c0 = std::max(0, static_cast<int>(std::floor(min_x)));
    const int c1 = std::min(width - 1, static_cast<int>(std::ceil(max_x)) - 1);
    const int r0 = std::max(0, static_cast<int>(std::floor(height - max_y)));
    const int r1 = std::min(height - 1, static_cast<int>(std::ceil(height - min_y)) - 1);
    Polygon triangle{};
    triangle[0] = {{a.x(), a.y()}};
    triangle[1] = {{b.x(), b.y()}};
    triangle[2] = {{c.x(), c.y()}};
    for (int r = r0; r <= r1; ++r)
      for (int col = c0; col <= c1; ++col) {
        const double x0 = col, y0 = height - r - 1;
        double area;
        if (min_x >= x0 && max_x <= x0 + 1 && min_y >= y0 && max_y <= y0 + 1) {
          area = 0.5 * n.z();  // the whole facet lies in this pixel
        } else {
          Polygon p = triangle, q{};
          int m = clip(p, 3, 0, x0, 1, q);
          m = clip(q, m, 0, x0 + 1, -1, p);
          m = clip(p, m, 1, y0, 1, q);
          m = clip(q, m, 1, y0 + 1, -1, p);
          if (m < 3) continue;
          area = area_of(p, m);
        }
        if (!(area > 0)) continue;
        PixelCover& pc = cover[static_cast<std::size_t>(r) * width + col];
        pc.normal += area * unit;
        pc.gradient += area * gradient;
        pc.area += area;
      }
  }
  return cover;
}

void require_image(const NormalImage& image) {
  if (image.width <= 0 || image.height <= 0 || image.normals.size() != image.pixel_count() ||
      image.foreground.size() != image.pixel_count())
    throw InvalidInputError("the normal image has no pixels or inconsistent sizes");
  if (std::find(image.foreground.begin(), image.foreground.end(), 1) == image.foreground.end())
    throw InvalidInputError("the normal image has no object pixel");
}

// Coverage below this (in square pixels) counts as no coverage: rounding at shared edges.
constexpr double kCovered = 1e-9;

}  // namespace

AppearanceError appearance_error(const ReliefMesh& relief, const NormalImage& image,
                                 const AppearanceOptions& options) {
  require_image(image);
  const std::vector<PixelCover> cover = cover_pixels(relief, image.width, image.height);
  AppearanceError e;
  if (options.keep_field) e.degrees.assign(image.pixel_count(), std::nanf(""));
  std::vector<double> angles;
  angles.reserve(image.pixel_count());
  for (std::size_t i = 0; i < image.pixel_count(); ++i) {
    if (!image.foreground[i]) continue;
    if (cover[i].area <= kCovered || cover[i].normal.squaredNorm() == 0) {
      ++e.uncovered;
      continue;
    }
    const Eigen::Vector3d m = cover[i].normal;
    const Eigen::Vector3d n = image.normals[i].cast<double>();
    // atan2 of sine and cosine stays accurate for the small angles that matter here.
    const double angle = std::atan2(m.cross(n).norm(), m.dot(n)) * 180.0 / M_PI;
    angles.push_back(angle);
    if (options.keep_field) e.degrees[i] = static_cast<float>(angle);
  }
  e.pixels = angles.size();
  if (angles.empty()) return e;
  double sum = 0, sum2 = 0;
  for (double a : angles) {
    sum += a;
    sum2 += a * a;
    e.max = std::max(e.max, a);
  }
  const auto count = static_cast<double>(angles.size());
  e.mean = sum / count;
  e.rms = std::sqrt(sum2 / count);
  auto quantile = [&](double q) {
    const auto k = std::min(angles.size() - 1, static_cast<std::size_t>(q * count));
    std::nth_element(angles.begin(), angles.begin() + static_cast<std::ptrdiff_t>(k), angles.end());
    return angles[k];
  };
  e.median = quantile(0.5);
  e.p95 = quantile(0.95);
  return e;
}

double best_height_scale(const ReliefMesh& relief, const NormalImage& image, double max_slope) {
  require_image(image);
  const std::vector<PixelCover> cover = cover_pixels(relief, image.width, image.height);
  double gg = 0, gt = 0;
  for (std::size_t i = 0; i < image.pixel_count(); ++i) {
    if (!image.foreground[i] || cover[i].area <= kCovered) continue;
    const Eigen::Vector3f& n = image.normals[i];
    if (!(n.z() > 0)) continue;
    const Eigen::Vector2d target(-n.x() / n.z(), -n.y() / n.z());
    if (target.norm() > max_slope) continue;
    const Eigen::Vector2d g = cover[i].gradient / cover[i].area;
    gg += g.squaredNorm();
    gt += g.dot(target);
  }
  return gg > 0 && gt > 0 ? gt / gg : 1.0;
}

ReliefMesh relief_top_surface(const ReliefMesh& written, const ReliefFrame& frame) {
  if (!(frame.xy_scale > 0) || !(frame.z_scale > 0) || !std::isfinite(frame.xy_scale) ||
      !std::isfinite(frame.z_scale))
    throw InvalidInputError("the relief's scales must be > 0");
  std::vector<int> keep;
  for (Eigen::Index f = 0; f < written.triangles.rows(); ++f) {
    const Eigen::Vector3d a = written.vertices.row(written.triangles(f, 0));
    const Eigen::Vector3d b = written.vertices.row(written.triangles(f, 1));
    const Eigen::Vector3d c = written.vertices.row(written.triangles(f, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a);
    // A solid's walls are exactly vertical (top and bottom vertices share x and y), so any
    // positive z marks the top; the tolerance only absorbs rounding of near-degenerate facets.
    if (n.z() > 1e-9 * n.norm()) keep.push_back(static_cast<int>(f));
  }
  if (keep.empty()) throw InvalidInputError("the relief has no upward-facing triangle");
  std::vector<int> index(static_cast<std::size_t>(written.vertices.rows()), -1);
  ReliefMesh top;
  top.triangles.resize(static_cast<Eigen::Index>(keep.size()), 3);
  int used = 0;
  for (std::size_t t = 0; t < keep.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      int& slot = index[static_cast<std::size_t>(written.triangles(keep[t], k))];
      if (slot < 0) slot = used++;
      top.triangles(static_cast<Eigen::Index>(t), k) = slot;
    }
  top.vertices.resize(used, 3);
  for (std::size_t v = 0; v < index.size(); ++v)
    if (index[v] >= 0) {
      const auto row = written.vertices.row(static_cast<Eigen::Index>(v));
      top.vertices.row(index[v]) << row(0) / frame.xy_scale, row(1) / frame.xy_scale,
          row(2) / frame.z_scale;
    }
  return top;
}

ReliefFrame fit_relief_frame(const ReliefMesh& written, const std::vector<std::uint8_t>& foreground,
                             int width, int height) {
  if (width <= 0 || height <= 0 ||
      foreground.size() != static_cast<std::size_t>(width) * static_cast<std::size_t>(height))
    throw InvalidInputError("the mask does not have width * height values");
  const ReliefMesh top = relief_top_surface(written);
  const Eigen::RowVector3d lo = top.vertices.colwise().minCoeff();
  const Eigen::RowVector3d hi = top.vertices.colwise().maxCoeff();
  // The object's pixel centres, which any relief of this image covers.
  double obj_x0 = 1e300, obj_x1 = -1e300, obj_y0 = 1e300, obj_y1 = -1e300;
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c)
      if (foreground[static_cast<std::size_t>(r) * width + c]) {
        obj_x0 = std::min(obj_x0, c + 0.5);
        obj_x1 = std::max(obj_x1, c + 0.5);
        obj_y0 = std::min(obj_y0, height - r - 0.5);
        obj_y1 = std::max(obj_y1, height - r - 0.5);
      }
  const bool any_object = obj_x0 <= obj_x1;
  // Tolerance in pixels: binary STL and PLY store float coordinates (7 digits).
  const double tol = 2e-3;
  auto on_centre = [&](double v, double limit) {
    const double k = std::round(v - 0.5);
    return std::abs(v - 0.5 - k) <= tol && k >= -tol && v <= limit + tol;
  };
  if (lo.x() > 0 && lo.y() > 0) {
    // The leftmost vertex is the centre of some column i; the largest scale that fits comes
    // first, and scales too large to cover the object fail the coverage test.
    for (int i = 0; i < width; ++i) {
      const double s = lo.x() / (i + 0.5);
      const double x1 = hi.x() / s, y0 = lo.y() / s, y1 = hi.y() / s;
      if (!on_centre(x1, width - 0.5) || !on_centre(y0, height - 0.5) ||
          !on_centre(y1, height - 0.5))
        continue;
      if (any_object && (i + 0.5 > obj_x0 + tol || x1 < obj_x1 - tol || y0 > obj_y0 + tol ||
                         y1 < obj_y1 - tol))
        continue;
      return ReliefFrame{s, s};
    }
  }
  throw InvalidInputError(
      "the relief's extent does not fit the image's pixel grid (was it made from this image, "
      "and only scaled?): its report's xy_scale and z_scale are needed");
}

}  // namespace basrelief
