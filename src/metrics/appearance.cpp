// The appearance error: how well a relief's surface reproduces the normals it was made from, and
// getting a written relief back into the pixel frame where that is measured.
#include <omp.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <utility>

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

// A convex polygon in the plane: a triangle clipped by a pixel's four sides has at most 7 points.
struct Polygon {
  double x[8], y[8];
  int n = 0;
};

// Keeps the part of `in` where sign * (coordinate - bound) >= 0 (Sutherland-Hodgman), the
// coordinate being x or y.
void clip(const Polygon& in, bool along_x, double bound, double sign, Polygon& out) {
  out.n = 0;
  const double* u = along_x ? in.x : in.y;
  for (int i = 0, j = in.n - 1; i < in.n; j = i++) {
    // The edge from point j to point i.
    const double dj = sign * (u[j] - bound), di = sign * (u[i] - bound);
    if ((dj >= 0) != (di >= 0)) {
      const double t = dj / (dj - di);
      out.x[out.n] = in.x[j] + (in.x[i] - in.x[j]) * t;
      out.y[out.n] = in.y[j] + (in.y[i] - in.y[j]) * t;
      ++out.n;
    }
    if (di >= 0) {
      out.x[out.n] = in.x[i];
      out.y[out.n] = in.y[i];
      ++out.n;
    }
  }
}

double area_of(const Polygon& p) {
  double twice = 0;
  for (int i = 0, j = p.n - 1; i < p.n; j = i++) twice += p.x[j] * p.y[i] - p.x[i] * p.y[j];
  return 0.5 * std::abs(twice);
}

// Rows a facet's bounding box touches, clamped to the image (empty when r0 > r1).
std::pair<int, int> rows_of(const ReliefMesh& relief, Eigen::Index f, int height) {
  double lo = 1e300, hi = -1e300;
  for (int k = 0; k < 3; ++k) {
    const double y = relief.vertices(relief.triangles(f, k), 1);
    lo = std::min(lo, y);
    hi = std::max(hi, y);
  }
  if (!std::isfinite(lo) || !std::isfinite(hi)) return {1, 0};
  const double top = std::clamp(std::floor(height - hi), 0.0, static_cast<double>(height));
  const double bottom = std::clamp(std::ceil(height - lo) - 1, -1.0, height - 1.0);
  return {static_cast<int>(top), static_cast<int>(bottom)};
}

// The object pixels' covers: slot[i] is pixel i's entry in `cover`, -1 on the background (a
// plaque's background would otherwise cost 48 bytes a pixel for nothing).
struct Coverage {
  std::vector<std::int32_t> slot;
  std::vector<PixelCover> cover;
  [[nodiscard]] const PixelCover* at(std::size_t i) const {
    return slot[i] < 0 ? nullptr : &cover[static_cast<std::size_t>(slot[i])];
  }
};

// Adds facet f's share of every object pixel in rows [row_lo, row_hi] to `coverage`.
void cover_by_facet(const ReliefMesh& relief, Eigen::Index f, int width, int height, int row_lo,
                    int row_hi, Coverage& coverage) {
  {
    const Eigen::Vector3d a = relief.vertices.row(relief.triangles(f, 0));
    const Eigen::Vector3d b = relief.vertices.row(relief.triangles(f, 1));
    const Eigen::Vector3d c = relief.vertices.row(relief.triangles(f, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a);
    // Facets seen from below or edge-on are no part of a height field's surface.
    if (!(n.z() > 0) || !n.allFinite()) return;
    const Eigen::Vector3d unit = n.normalized();
    const Eigen::Vector2d gradient(-n.x() / n.z(), -n.y() / n.z());
    const double min_x = std::min({a.x(), b.x(), c.x()}), max_x = std::max({a.x(), b.x(), c.x()});
    const double min_y = std::min({a.y(), b.y(), c.y()}), max_y = std::max({a.y(), b.y(), c.y()});
    const int c0 = std::max(0, static_cast<int>(std::floor(min_x)));
    const int c1 = std::min(width - 1, static_cast<int>(std::ceil(max_x)) - 1);
    const int r0 = std::max(row_lo, static_cast<int>(std::floor(height - max_y)));
    const int r1 = std::min(row_hi, static_cast<int>(std::ceil(height - min_y)) - 1);
    Polygon triangle;
    triangle.n = 3;
    triangle.x[0] = a.x(), triangle.y[0] = a.y();
    triangle.x[1] = b.x(), triangle.y[1] = b.y();
    triangle.x[2] = c.x(), triangle.y[2] = c.y();
    // Edge functions e_k(x, y) = ex_k x + ey_k y + e0_k, >= 0 inside (counter-clockwise). Over a
    // unit square they range from e(corner) + min(0, ex) + min(0, ey) to the same with max.
    double ex[3], ey[3], e0[3];
    const Eigen::Vector3d* corner[3] = {&a, &b, &c};
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d& p = *corner[k];
      const Eigen::Vector3d& q = *corner[(k + 1) % 3];
      ex[k] = -(q.y() - p.y());
      ey[k] = q.x() - p.x();
      e0[k] = -(ex[k] * p.x() + ey[k] * p.y());
    }
    for (int r = r0; r <= r1; ++r)
      for (int col = c0; col <= c1; ++col) {
        const std::size_t i = static_cast<std::size_t>(r) * width + col;
        const std::int32_t slot = coverage.slot[i];
        if (slot < 0) continue;  // most of a plaque is background: no clipping there
        const double x0 = col, y0 = height - r - 1;
        bool inside = true, outside = false;
        for (int k = 0; k < 3; ++k) {
          const double e = ex[k] * x0 + ey[k] * y0 + e0[k];
          inside = inside && e + std::min(0.0, ex[k]) + std::min(0.0, ey[k]) >= 0;
          outside = outside || e + std::max(0.0, ex[k]) + std::max(0.0, ey[k]) <= 0;
        }
        if (outside) continue;
        double area;
        if (inside) {
          area = 1;  // the pixel lies in the facet (most pixels under a large facet)
        } else if (min_x >= x0 && max_x <= x0 + 1 && min_y >= y0 && max_y <= y0 + 1) {
          area = 0.5 * n.z();  // the whole facet lies in this pixel
        } else {
          // Only the sides the facet crosses need a clip.
          Polygon p, q;
          const Polygon* cur = &triangle;
          auto side = [&](bool along_x, double bound, double sign) {
            Polygon& next = cur == &p ? q : p;
            clip(*cur, along_x, bound, sign, next);
            cur = &next;
          };
          if (min_x < x0) side(true, x0, 1);
          if (max_x > x0 + 1) side(true, x0 + 1, -1);
          if (min_y < y0) side(false, y0, 1);
          if (max_y > y0 + 1) side(false, y0 + 1, -1);
          if (cur->n < 3) continue;
          area = area_of(*cur);
        }
        if (!(area > 0)) continue;
        PixelCover& pc = coverage.cover[static_cast<std::size_t>(slot)];
        pc.normal += area * unit;
        pc.gradient += area * gradient;
        pc.area += area;
      }
  }
}

// Every facet's unit normal and gradient spread over the object's pixel squares it overlaps
// (`object`: width * height flags). Pixel (col, row) is the square [col, col + 1] x
// [height - row - 1, height - row]. Bands of rows run in parallel; each pixel belongs to one band
// and adds its facets in index order, so the sums do not depend on the number of threads.
Coverage cover_pixels(const ReliefMesh& relief, const std::vector<std::uint8_t>& object, int width,
                      int height) {
  Coverage coverage;
  coverage.slot.assign(object.size(), -1);
  std::int32_t used = 0;
  for (std::size_t i = 0; i < object.size(); ++i)
    if (object[i]) {
      if (used == INT32_MAX) throw InvalidInputError("the image has too many object pixels");
      coverage.slot[i] = used++;
    }
  coverage.cover.resize(static_cast<std::size_t>(used));
  const int bands = std::clamp(4 * omp_get_max_threads(), 1, height);
  auto band_of = [&](int row) { return static_cast<int>(static_cast<long>(row) * bands / height); };
  std::vector<std::vector<Eigen::Index>> members(static_cast<std::size_t>(bands));
  for (Eigen::Index f = 0; f < relief.triangles.rows(); ++f) {
    const auto [r0, r1] = rows_of(relief, f, height);
    if (r0 > r1) continue;
    for (int b = band_of(r0); b <= band_of(r1); ++b)
      members[static_cast<std::size_t>(b)].push_back(f);
  }
#pragma omp parallel for schedule(dynamic, 1)
  for (int b = 0; b < bands; ++b) {
    // Rows r with band_of(r) == b.
    const int lo = static_cast<int>((static_cast<long>(b) * height + bands - 1) / bands);
    const int hi = static_cast<int>((static_cast<long>(b + 1) * height + bands - 1) / bands) - 1;
    for (Eigen::Index f : members[static_cast<std::size_t>(b)])
      cover_by_facet(relief, f, width, height, lo, hi, coverage);
  }
  return coverage;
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
  const Coverage coverage = cover_pixels(relief, image.foreground, image.width, image.height);
  AppearanceError e;
  if (options.keep_field) e.degrees.assign(image.pixel_count(), std::nanf(""));
  std::vector<double> angles;
  angles.reserve(image.pixel_count());
  for (std::size_t i = 0; i < image.pixel_count(); ++i) {
    if (!image.foreground[i]) continue;
    const PixelCover* pc = coverage.at(i);
    if (!pc || pc->area <= kCovered || pc->normal.squaredNorm() == 0) {
      ++e.uncovered;
      continue;
    }
    const Eigen::Vector3d m = pc->normal;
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
  const Coverage coverage = cover_pixels(relief, image.foreground, image.width, image.height);
  double gg = 0, gt = 0;
  for (std::size_t i = 0; i < image.pixel_count(); ++i) {
    const PixelCover* pc = coverage.at(i);
    if (!pc || pc->area <= kCovered) continue;
    const Eigen::Vector3f& n = image.normals[i];
    if (!(n.z() > 0)) continue;
    const Eigen::Vector2d target(-n.x() / n.z(), -n.y() / n.z());
    if (target.norm() > max_slope) continue;
    const Eigen::Vector2d g = pc->gradient / pc->area;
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
      top.vertices.row(index[v]) << (row(0) - frame.offset.x()) / frame.xy_scale,
          (row(1) - frame.offset.y()) / frame.xy_scale, (row(2) - frame.offset.z()) / frame.z_scale;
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
      if (any_object &&
          (i + 0.5 > obj_x0 + tol || x1 < obj_x1 - tol || y0 > obj_y0 + tol || y1 < obj_y1 - tol))
        continue;
      return ReliefFrame{s, s};
    }
  }
  // Moved to start at x = y = 0 (an origin other than the image's): a plaque's top covers every
  // pixel centre, so its extent gives the scale; heights move too, but slopes do not care.
  if (std::abs(lo.x()) <= 1e-6 * (hi.x() - lo.x()) &&
      std::abs(lo.y()) <= 1e-6 * (hi.y() - lo.y()) && width > 1 && height > 1) {
    const double s = hi.x() / (width - 1);
    // Every vertex on the plaque's rim lies on a pixel centre, at a whole number of pixels
    // from the corner.
    auto whole = [&](double v) { return std::abs(v / s - std::round(v / s)) <= tol; };
    bool on_grid = s > 0 && std::abs(hi.y() / s - (height - 1)) <= tol;
    for (Eigen::Index v = 0; on_grid && v < top.vertices.rows(); ++v) {
      const double x = top.vertices(v, 0), y = top.vertices(v, 1);
      const bool rim = whole(x) && (std::abs(x) <= tol * s || std::abs(x - hi.x()) <= tol * s);
      const bool rim_y = std::abs(y) <= tol * s || std::abs(y - hi.y()) <= tol * s;
      if (rim || rim_y) on_grid = whole(x) && whole(y);
    }
    if (on_grid) return ReliefFrame{s, s, Eigen::Vector3d(-0.5 * s, -0.5 * s, 0.0)};
  }
  throw InvalidInputError(
      "the relief's extent does not fit the image's pixel grid (was it made from this image, "
      "and only scaled, or moved to start at 0 as a plaque?): its report's xy_scale, z_scale and "
      "offset are needed");
}

}  // namespace basrelief
