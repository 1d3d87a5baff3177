#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "basrelief/edit.h"

namespace basrelief {

namespace {

void require_image(const NormalImage& image, const char* what) {
  if (image.width <= 0 || image.height <= 0 || image.normals.size() != image.pixel_count() ||
      image.foreground.size() != image.pixel_count())
    throw InvalidInputError(std::string("the ") + what + " image's arrays do not match its size " +
                                std::to_string(image.width) + " x " + std::to_string(image.height),
                            what[0] == 'o' ? "original" : "");
}

// Per pixel of the stroke's box: the distance to the line and the offset from the line's
// nearest point (image coordinates, y down).
struct DistanceField {
  PixelBox box;
  std::vector<double> distance;
  std::vector<Eigen::Vector2d> offset;
  [[nodiscard]] std::size_t at(int c, int r) const {
    return static_cast<std::size_t>(r - box.row0) * static_cast<std::size_t>(box.col1 - box.col0) +
           static_cast<std::size_t>(c - box.col0);
  }
};

DistanceField distance_field(const NormalImage& image, const Stroke& s) {
  DistanceField f;
  double x0 = std::numeric_limits<double>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
  for (const Eigen::Vector2d& p : s.points) {
    x0 = std::min(x0, p.x());
    y0 = std::min(y0, p.y());
    x1 = std::max(x1, p.x());
    y1 = std::max(y1, p.y());
  }
  const auto clamp_col = [&](double v) {
    return static_cast<int>(std::clamp(v, 0.0, static_cast<double>(image.width)));
  };
  const auto clamp_row = [&](double v) {
    return static_cast<int>(std::clamp(v, 0.0, static_cast<double>(image.height)));
  };
  f.box = {clamp_col(std::floor(x0 - s.radius)), clamp_row(std::floor(y0 - s.radius)),
           clamp_col(std::ceil(x1 + s.radius) + 1), clamp_row(std::ceil(y1 + s.radius) + 1)};
  if (f.box.empty()) return f;
  const std::size_t n = static_cast<std::size_t>(f.box.col1 - f.box.col0) *
                        static_cast<std::size_t>(f.box.row1 - f.box.row0);
  f.distance.assign(n, std::numeric_limits<double>::infinity());
  f.offset.assign(n, Eigen::Vector2d::Zero());
  // A dab is a segment of length 0.
  const std::size_t segments = std::max<std::size_t>(1, s.points.size() - 1);
  for (std::size_t i = 0; i < segments; ++i) {
    const Eigen::Vector2d a = s.points[i];
    const Eigen::Vector2d b = s.points[std::min(i + 1, s.points.size() - 1)];
    const Eigen::Vector2d ab = b - a;
    const double len2 = ab.squaredNorm();
    const int c0 = std::max(f.box.col0, clamp_col(std::floor(std::min(a.x(), b.x()) - s.radius)));
    const int c1 =
        std::min(f.box.col1, clamp_col(std::ceil(std::max(a.x(), b.x()) + s.radius) + 1));
    const int r0 = std::max(f.box.row0, clamp_row(std::floor(std::min(a.y(), b.y()) - s.radius)));
    const int r1 =
        std::min(f.box.row1, clamp_row(std::ceil(std::max(a.y(), b.y()) + s.radius) + 1));
    for (int r = r0; r < r1; ++r)
      for (int c = c0; c < c1; ++c) {
        const Eigen::Vector2d p(c + 0.5, r + 0.5);
        const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
        const Eigen::Vector2d d = p - (a + t * ab);
        const double dist = d.norm();
        const std::size_t k = f.at(c, r);
        if (dist < f.distance[k]) {
          f.distance[k] = dist;
          f.offset[k] = d;
        }
      }
  }
  return f;
}

Eigen::Vector3f unit_or_up(const Eigen::Vector3d& v) {
  const double n = v.norm();
  if (!(n > 1e-12) || !std::isfinite(n)) return Eigen::Vector3f(0, 0, 1);
  return (v / n).cast<float>();
}

}  // namespace

Brush parse_brush(const std::string& text) {
  for (Brush b :
       {Brush::Flatten, Brush::Smooth, Brush::Raise, Brush::Lower, Brush::Erase, Brush::Restore})
    if (text == brush_name(b)) return b;
  throw InvalidInputError(
      "a brush is flatten, smooth, raise, lower, erase or restore, not '" + text + "'", "brush");
}

const char* brush_name(Brush brush) {
  switch (brush) {
    case Brush::Flatten:
      return "flatten";
    case Brush::Smooth:
      return "smooth";
    case Brush::Raise:
      return "raise";
    case Brush::Lower:
      return "lower";
    case Brush::Erase:
      return "erase";
    case Brush::Restore:
      break;
  }
  return "restore";
}

double brush_weight(double distance, double radius) {
  if (!(distance < radius)) return 0;
  const double u = distance / radius;
  return (1 - u * u) * (1 - u * u);
}

PixelBox apply_stroke(NormalImage& image, const Stroke& stroke, const NormalImage* original) {
  require_image(image, "edited");
  if (stroke.points.empty()) throw InvalidInputError("a stroke needs at least one point", "points");
  for (const Eigen::Vector2d& p : stroke.points)
    if (!p.allFinite() || std::abs(p.x()) > 1e9 || std::abs(p.y()) > 1e9)
      throw InvalidInputError("a stroke's points must be finite pixel coordinates", "points");
  if (!(stroke.radius > 0) || !std::isfinite(stroke.radius) || stroke.radius > 1e6)
    throw InvalidInputError(
        "a brush radius must be > 0 pixels, not " + std::to_string(stroke.radius), "radius");
  if (!(stroke.strength >= 0 && stroke.strength <= 1))
    throw InvalidInputError(
        "a brush strength must be in [0, 1], not " + std::to_string(stroke.strength), "strength");
  if (stroke.brush == Brush::Restore) {
    if (!original || original->width != image.width || original->height != image.height)
      throw InvalidInputError("restoring needs the original image, of the edited image's size",
                              "original");
    require_image(*original, "original");
  }

  const DistanceField f = distance_field(image, stroke);
  const PixelBox& box = f.box;
  if (box.empty()) return box;
  const double r = stroke.radius, s = stroke.strength;

  // Smooth reads the normals as they were before the stroke: a window of about a quarter of
  // the radius, object pixels only.
  std::vector<Eigen::Vector3f> before;
  int window = 0;
  if (stroke.brush == Brush::Smooth) {
    window = std::max(1, static_cast<int>(std::lround(r / 4)));
    before = image.normals;
  }

  for (int row = box.row0; row < box.row1; ++row)
    for (int col = box.col0; col < box.col1; ++col) {
      const std::size_t k = f.at(col, row);
      const double w = brush_weight(f.distance[k], r);
      if (w <= 0) continue;
      const std::size_t i = image.index(col, row);
      Eigen::Vector3f& n = image.normals[i];
      switch (stroke.brush) {
        case Brush::Erase:
          image.foreground[i] = 0;
          n = Eigen::Vector3f(0, 0, 1);
          continue;
        case Brush::Restore:
          image.foreground[i] = original->foreground[i];
          n = original->normals[i];
          continue;
        default:
          break;
      }
      if (!image.foreground[i]) continue;
      const Eigen::Vector3d m = n.cast<double>();
      if (stroke.brush == Brush::Flatten) {
        n = unit_or_up((1 - s * w) * m + s * w * Eigen::Vector3d::UnitZ());
      } else if (stroke.brush == Brush::Smooth) {
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        for (int rr = std::max(0, row - window); rr <= std::min(image.height - 1, row + window);
             ++rr)
          for (int cc = std::max(0, col - window); cc <= std::min(image.width - 1, col + window);
               ++cc)
            if (image.foreground[image.index(cc, rr)])
              sum += before[image.index(cc, rr)].cast<double>();
        n = unit_or_up((1 - s * w) * m + s * w * unit_or_up(sum).cast<double>());
      } else {
        // h(d) = A (1 - (d/r)^2)^2, so dh/dd = -4 A d (1 - (d/r)^2) / r^2 and grad h =
        // dh/dd * offset / d = -4 A (1 - (d/r)^2) / r^2 * offset: defined on the line too.
        const double amplitude = (stroke.brush == Brush::Raise ? 1.0 : -1.0) * s * r;
        const double d = f.distance[k];
        const double g = -4 * amplitude * (1 - (d / r) * (d / r)) / (r * r);
        // The offset is in image coordinates (y down); slopes are in the plane's (y up).
        const double gx = g * f.offset[k].x(), gy = -g * f.offset[k].y();
        const double nz = std::max(m.z(), 1e-6);
        const double zx = -m.x() / nz + gx, zy = -m.y() / nz + gy;
        n = unit_or_up(Eigen::Vector3d(-zx, -zy, 1));
      }
    }
  return box;
}

}  // namespace basrelief
