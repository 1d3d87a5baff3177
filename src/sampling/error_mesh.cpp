// Error-driven meshing of a height field: greedy insertion of the worst pixel (Garland &
// Heckbert 1995) into a triangulation of pixel centres.
//
// The triangulation is written here rather than taken from CGAL's Delaunay_triangulation_2
// (used until session 3) because what this mesher wins on is a choice CGAL does not let its
// caller make: which diagonal a quadrilateral takes. Choosing it by the heights (flip an edge
// when that lowers the quadrilateral's largest error) takes 13-23% fewer triangles for the same
// bound than Delaunay greedy insertion as hmm does it (README, issue 11). The rest is simpler
// than a general triangulation: the point to insert is known to lie in (or on an edge of) its
// triangle, so there is no point location, and on integer pixel coordinates every predicate is
// exact in integer arithmetic.
//
// After each insertion only the new vertex's star changes: its triangles are rescanned and
// their entries in an indexed max-heap (one candidate per triangle) updated in place.
#include <omp.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <exception>
#include <memory>
#include <mutex>
#include <system_error>
#include <thread>

#include "basrelief/sampling.h"
#include "sampling/triangle_scan.h"

namespace basrelief {

namespace {

using Int = std::int64_t;
__extension__ typedef __int128 Wide;  // GCC's and Clang's 128-bit integer

}  // namespace

namespace detail {

// The lanes' variants of worst_row. Debian's binaries are for the baseline x86-64 (SSE2), so the
// AVX2 one is compiled for it alone, chosen at run time where the processor has it: on single
// precision heights that is 8 pixels a step, not 4. AVX2 only, not FMA: the terms must round as
// the scalar loop's do.
namespace {

WorstRow worst_row_one(const float* v, int w, int h, const TriangleRows& r, const ScanPlane& p,
                       double limit, const double* f) {
  return worst_row<float, 1>(v, w, h, r, p, limit, f);
}
WorstRow worst_row_one(const double* v, int w, int h, const TriangleRows& r, const ScanPlane& p,
                       double limit, const double* f) {
  return worst_row<double, 1>(v, w, h, r, p, limit, f);
}
WorstRow worst_row_narrow(const float* v, int w, int h, const TriangleRows& r, const ScanPlane& p,
                          double limit, const double* f) {
  return worst_row<float, 4>(v, w, h, r, p, limit, f);
}
WorstRow worst_row_narrow(const double* v, int w, int h, const TriangleRows& r, const ScanPlane& p,
                          double limit, const double* f) {
  return worst_row<double, 2>(v, w, h, r, p, limit, f);
}
#if defined(__x86_64__)
__attribute__((target("avx2"))) WorstRow worst_row_wide(const float* v, int w, int h,
                                                        const TriangleRows& r, const ScanPlane& p,
                                                        double limit, const double* f) {
  return worst_row<float, 8>(v, w, h, r, p, limit, f);
}
__attribute__((target("avx2"))) WorstRow worst_row_wide(const double* v, int w, int h,
                                                        const TriangleRows& r, const ScanPlane& p,
                                                        double limit, const double* f) {
  return worst_row<double, 4>(v, w, h, r, p, limit, f);
}
#endif

// In double on float storage.
WorstRow widened_one(const float* v, int w, int h, const TriangleRows& r, const ScanPlane& p,
                     double limit) {
  return worst_row<double, 1, float>(v, w, h, r, p, limit, nullptr);
}
WorstRow widened_narrow(const float* v, int w, int h, const TriangleRows& r, const ScanPlane& p,
                        double limit) {
  return worst_row<double, 2, float>(v, w, h, r, p, limit, nullptr);
}
#if defined(__x86_64__)
__attribute__((target("avx2"))) WorstRow widened_wide(const float* v, int w, int h,
                                                      const TriangleRows& r, const ScanPlane& p,
                                                      double limit) {
  return worst_row<double, 4, float>(v, w, h, r, p, limit, nullptr);
}
#endif

template <typename T>
WorstRow worst_row_of(ScanLanes lanes, const T* v, int w, int h, const TriangleRows& r,
                      const ScanPlane& p, double limit, const double* f) {
  switch (lanes) {
    case ScanLanes::One:
      return worst_row_one(v, w, h, r, p, limit, f);
    case ScanLanes::Narrow:
      return worst_row_narrow(v, w, h, r, p, limit, f);
    case ScanLanes::Wide:
      break;
  }
#if defined(__x86_64__)
  return worst_row_wide(v, w, h, r, p, limit, f);
#else
  return worst_row_narrow(v, w, h, r, p, limit, f);
#endif
}

}  // namespace

ScanLanes widest_scan_lanes(std::size_t pixels) {
  if (pixels < 16) return ScanLanes::One;
#if defined(__x86_64__)
  if (__builtin_cpu_supports("avx2")) return ScanLanes::Wide;
#endif
  return ScanLanes::Narrow;
}

WorstRow worst_row_in(ScanLanes lanes, const float* values, int width, int height,
                      const TriangleRows& rows, const ScanPlane& plane, double limit,
                      const double* prefetch) {
  return worst_row_of(lanes, values, width, height, rows, plane, limit, prefetch);
}
WorstRow worst_row_in(ScanLanes lanes, const double* values, int width, int height,
                      const TriangleRows& rows, const ScanPlane& plane, double limit,
                      const double* prefetch) {
  return worst_row_of(lanes, values, width, height, rows, plane, limit, prefetch);
}

WorstRow worst_row_in_double(ScanLanes lanes, const float* values, int width, int height,
                             const TriangleRows& rows, const ScanPlane& plane, double limit) {
  switch (lanes) {
    case ScanLanes::One:
      return widened_one(values, width, height, rows, plane, limit);
    case ScanLanes::Narrow:
      return widened_narrow(values, width, height, rows, plane, limit);
    case ScanLanes::Wide:
      break;
  }
#if defined(__x86_64__)
  return widened_wide(values, width, height, rows, plane, limit);
#else
  return widened_narrow(values, width, height, rows, plane, limit);
#endif
}

}  // namespace detail

namespace {

using detail::ScanPlane;
using detail::TriangleRows;
using detail::WorstRow;

struct Scan {
  double error = 0;      ///< Largest |plane - height| over the triangle's non-vertex pixels.
  int pixel = -1;        ///< Where; -1 if the triangle covers no pixel but its corners.
  bool complete = true;  ///< False if the scan stopped at an error above its limit.
};

class GreedyMesher {
 public:
  /// Meshes the pixels of columns first_column..last_column (the scans look nowhere else):
  /// the whole image, or a piece beside a seam whose vertices are given.
  /// `coarse`: the heights in single precision; `floats_exact`: whether that is every one of them
  /// exactly (a depth image's are floats), so that single heights are read from it.
  GreedyMesher(std::span<const double> heights, const float* coarse, bool floats_exact, int width,
               int height, ErrorMeshTriangulation rule, int first_column, int last_column)
      : heights_(heights.data()),
        coarse_(coarse),
        exact_floats_(floats_exact ? coarse : nullptr),
        width_(width),
        height_(height),
        first_column_(first_column),
        last_column_(last_column),
        rule_(rule),
        lanes_(detail::widest_scan_lanes(static_cast<std::size_t>(width) * height)) {}

  /// The four corners, as two triangles with the better diagonal.
  void start() {
    const int w = width_ - 1, h = height_ - 1;
    const int c0 = add_vertex(0, 0), c1 = add_vertex(w, 0), c2 = add_vertex(w, h),
              c3 = add_vertex(0, h);
    const int t0 = new_triangle(), t1 = new_triangle();
    set_triangle(t0, c0, c1, c2, -1, -1, 3 * t1);
    set_triangle(t1, c0, c2, c3, 3 * t0 + 2, -1, -1);
    legalize_from(3 * t0 + 2);  // the diagonal c2 -> c0, seen from c1
    flush();
  }

  /// A convex polygon (counter-clockwise, pixel coordinates with y up; points may lie on its
  /// sides), fanned from its first corner and flipped to Delaunay. The fan's triangles must not
  /// be flat: no side but the first's and the last's may hold the first corner.
  void start_polygon(const std::vector<std::array<int, 2>>& corners) {
    const int apex = add_vertex(corners[0][0], corners[0][1]);
    int last = add_vertex(corners[1][0], corners[1][1]);
    int previous = -1;
    std::vector<int> interior;
    for (std::size_t i = 2; i < corners.size(); ++i) {
      const int v = add_vertex(corners[i][0], corners[i][1]);
      const int t = new_triangle();
      set_triangle(t, apex, last, v, previous >= 0 ? 3 * previous + 2 : -1, -1, -1);
      if (previous >= 0) interior.push_back(3 * t);
      previous = t;
      last = v;
    }
    // Lawson's flips: each edge whose quadrilateral's fourth corner lies inside the circle.
    while (!interior.empty()) {
      const int h = interior.back();
      interior.pop_back();
      const int g = twin_[h];
      if (g < 0) continue;
      const int x = vertex_of_[h], y = vertex_of_[next(h)], p = vertex_of_[prev(h)];
      const int q = vertex_of_[prev(g)];
      if (in_circle(x, y, p, q) <= 0) continue;
      const int t = h / 3, u = g / 3;
      const int t_xq = twin_[next(g)], t_qy = twin_[prev(g)];
      const int t_yp = twin_[next(h)], t_px = twin_[prev(h)];
      set_triangle(t, x, q, p, t_xq, 3 * u + 2, t_px);
      set_triangle(u, q, y, p, t_qy, t_yp, 3 * t + 1);
      for (const int e : {3 * t, 3 * t + 2, 3 * u, 3 * u + 1}) interior.push_back(e);
    }
    flush();
  }

  [[nodiscard]] bool empty() const { return heap_.empty(); }
  [[nodiscard]] double worst_error() const { return heap_.empty() ? 0.0 : heap_key_[heap_[0]]; }
  [[nodiscard]] std::size_t triangle_count() const { return vertex_of_.size() / 3; }

  /// Inserts the worst pixel of the worst triangle; with `journal`, so that undo_to can take it
  /// back (without, every insertion before it must be kept).
  void insert_worst(bool journal = false) {
    if (journal) {
      begin_journal();
      insert<true>();
    } else {
      first_marked_ = insertions_ + 2;  // marks_ is empty
      insert<false>();
    }
  }

 private:
  // J: with the journal, a template argument so that the loop without it is the code it was
  // before the journal (a flag tested at run time cost 2.5% more instructions there).
  template <bool J>
  void insert() {
    ++insertions_;
    const int t = heap_[0];
    const int pixel = candidate_[static_cast<std::size_t>(t)];
    const int p = add_vertex(pixel % width_, height_ - 1 - pixel / width_);
    const int a = vertex_of_[3 * t], b = vertex_of_[3 * t + 1], c = vertex_of_[3 * t + 2];
    const Int o[3] = {orient(a, b, p), orient(b, c, p), orient(c, a, p)};
    int on_edge = -1;
    for (int k = 0; k < 3; ++k)
      if (o[k] == 0) on_edge = k;
    if (on_edge < 0)
      split_triangle<J>(t, p);
    else
      split_edge<J>(3 * t + on_edge, p);
    flush<J>();
  }

 public:
  /// Scans again in double precision the triangles not so scanned yet, and updates the heap:
  /// then every triangle's error is its exact largest one.
  void rescan_exactly() { rescan_exactly_from(-HUGE_VAL); }

  /// The same for the last time (no insertion follows): only the triangles whose exact error
  /// may reach the largest stored one, so that worst_error() is then the exact largest error as
  /// after rescan_exactly(). A stored error is the exact one at a pixel of its triangle, so the
  /// largest is a lower bound of the exact maximum; a triangle's exact error exceeds its stored
  /// one by at most twice the single-precision pass's rounding, below `rounding`. On the armadillo
  /// at 1024 px and 250k triangles the meshing took 8% fewer instructions (2.15 G -> 1.97 G).
  void rescan_exactly_last(double rounding) {
    rescan_exactly_from(heap_.empty() ? 0.0 : worst_error() - rounding);
  }

  /// Rescans the triangles whose stored error is at least `from`.
  void rescan_exactly_from(double from) {
    for (std::size_t t = 0; t < triangle_count(); ++t) {
      if (exact_[t] || error_[t] < from) continue;
      const int i = static_cast<int>(t);
      const Scan s =
          scan(vertex_of_[3 * t], vertex_of_[3 * t + 1], vertex_of_[3 * t + 2], HUGE_VAL, true);
      store(i, s);
      exact_[t] = 1;
      if (s.pixel >= 0 && s.error > 0)
        heap_update(i);
      else
        heap_remove(i);
    }
  }

  [[nodiscard]] std::size_t insertions() const { return insertions_; }

  /// The insertions up to the `kept`-th are final: what they changed need not be kept.
  void keep(std::size_t kept) {
    if (marks_.empty() || kept < first_marked_) return;
    const std::size_t drop = std::min(kept - first_marked_ + 1, marks_.size());
    if (drop == marks_.size()) {
      marks_.clear();
      journal_.clear();
    } else if (2 * marks_[drop].journal >= journal_.size()) {  // each record moved at most once
      const std::size_t from = marks_[drop].journal;
      journal_.erase(journal_.begin(), journal_.begin() + static_cast<std::ptrdiff_t>(from));
      marks_.erase(marks_.begin(), marks_.begin() + static_cast<std::ptrdiff_t>(drop));
      for (Mark& m : marks_) m.journal -= from;
    } else {
      return;
    }
    first_marked_ += drop;
  }

  /// Takes back the insertions after the `kept`-th (journaled, not kept): the triangulation, the
  /// errors and the heap's order are then those after `kept` insertions.
  void undo_to(std::size_t kept) {
    if (kept >= insertions_) return;
    const Mark mark = marks_.at(kept + 1 - first_marked_);  // the first one taken back
    for (std::size_t e = journal_.size(); e-- > mark.journal;) {
      const Record& r = journal_[e];
      const auto ut = static_cast<std::size_t>(r.triangle);
      for (int k = 0; k < 3; ++k) {
        vertex_of_[3 * ut + k] = r.corners[k];
        twin_[3 * ut + k] = r.twins[k];
      }
      error_[ut] = r.error;
      candidate_[ut] = r.candidate;
      scanned_[ut] = r.scanned;
      exact_[ut] = r.exact;
    }
    x_.resize(mark.vertices);
    y_.resize(mark.vertices);
    z_.resize(mark.vertices);
    for (auto* v : {&vertex_of_, &twin_}) v->resize(3 * mark.triangles);
    for (auto* v : {&error_, &heap_key_}) v->resize(mark.triangles);
    for (auto* v : {&candidate_, &heap_position_}) v->resize(mark.triangles);
    for (auto* v : {&scanned_, &exact_, &pending_flag_}) v->resize(mark.triangles);
    journal_.clear();
    marks_.clear();
    first_marked_ = kept + 1;
    insertions_ = kept;
    // The heap anew: its top (the largest error, then the lowest index) does not depend on the
    // order of its array.
    heap_.clear();
    std::fill(heap_position_.begin(), heap_position_.end(), -1);
    for (std::size_t t = 0; t < triangle_count(); ++t)
      if (candidate_[t] >= 0 && error_[t] > 0) heap_update(static_cast<int>(t));
  }

  [[nodiscard]] std::size_t vertex_count() const { return x_.size(); }
  [[nodiscard]] int column_of(int v) const { return x_[static_cast<std::size_t>(v)]; }
  [[nodiscard]] int row_up_of(int v) const { return y_[static_cast<std::size_t>(v)]; }
  [[nodiscard]] double height_of(int v) const { return z_[static_cast<std::size_t>(v)]; }
  [[nodiscard]] int corner(std::size_t t, int k) const { return vertex_of_[3 * t + k]; }
  std::size_t pixel_of(int v) const {
    return static_cast<std::size_t>(height_ - 1 - y_[static_cast<std::size_t>(v)]) * width_ +
           x_[static_cast<std::size_t>(v)];
  }

 private:
  // Halfedge h belongs to triangle h / 3 and runs from vertex_of_[h] to the next corner.
  static int next(int h) { return h % 3 == 2 ? h - 2 : h + 1; }
  static int prev(int h) { return h % 3 == 0 ? h + 2 : h - 1; }

  /// One height, exactly. From the single-precision copy where that holds them all: the scans'
  /// first pass has just read it, where the double array (twice the size, 7 MB at 1024 px) is
  /// mostly out of cache; its misses took a twentieth of a 1024 px run.
  double height_at(std::size_t pixel) const {
    return exact_floats_ ? static_cast<double>(exact_floats_[pixel]) : heights_[pixel];
  }

  int add_vertex(int x, int y) {
    x_.push_back(x);
    y_.push_back(y);
    const std::size_t pixel = static_cast<std::size_t>(height_ - 1 - y) * width_ + x;
    z_.push_back(height_at(pixel));
    return static_cast<int>(x_.size()) - 1;
  }

  /// Twice the signed area of (a, b, c): > 0 counter-clockwise.
  [[gnu::always_inline]] Int orient(int a, int b, int c) const {
    const auto ua = static_cast<std::size_t>(a), ub = static_cast<std::size_t>(b),
               uc = static_cast<std::size_t>(c);
    return Int{x_[ub] - x_[ua]} * (y_[uc] - y_[ua]) - Int{y_[ub] - y_[ua]} * (x_[uc] - x_[ua]);
  }

  /// > 0 if d lies inside the circle through the counter-clockwise a, b, c; 0 on it. Exact in
  /// 128 bits for coordinates below 2^30 (checked by error_driven_mesh).
  Wide in_circle(int a, int b, int c, int d) const {
    const auto ud = static_cast<std::size_t>(d);
    auto row = [&](int v, Wide& dx, Wide& dy, Wide& lift) {
      dx = x_[static_cast<std::size_t>(v)] - x_[ud];
      dy = y_[static_cast<std::size_t>(v)] - y_[ud];
      lift = dx * dx + dy * dy;
    };
    Wide ax, ay, al, bx, by, bl, cx, cy, cl;
    row(a, ax, ay, al);
    row(b, bx, by, bl);
    row(c, cx, cy, cl);
    return ax * (by * cl - bl * cy) - ay * (bx * cl - bl * cx) + al * (bx * cy - by * cx);
  }

  // flatten: the vectors' push_back inlined (GCC left it out of line here: 29 M instructions of
  // calls at 250k triangles).
  [[gnu::flatten]] int new_triangle() {
    const int t = static_cast<int>(triangle_count());
    for (int k = 0; k < 3; ++k) {
      vertex_of_.push_back(-1);
      twin_.push_back(-1);
    }
    error_.push_back(0);
    heap_key_.push_back(0);
    candidate_.push_back(-1);
    heap_position_.push_back(-1);
    scanned_.push_back(0);
    exact_.push_back(0);
    pending_flag_.push_back(0);
    return t;
  }

  /// Triangle t becomes (a, b, c); t_ab, t_bc, t_ca: the twins of its edges (-1 on the hull).
  template <bool J = false>
  [[gnu::flatten]] void set_triangle(int t, int a, int b, int c, int t_ab, int t_bc, int t_ca) {
    const int corners[3] = {a, b, c}, twins[3] = {t_ab, t_bc, t_ca};
    if constexpr (J) note(t, twins);
    for (int k = 0; k < 3; ++k) {
      vertex_of_[3 * t + k] = corners[k];
      twin_[3 * t + k] = twins[k];
      if (twins[k] >= 0) twin_[twins[k]] = 3 * t + k;
    }
    const auto ut = static_cast<std::size_t>(t);
    scanned_[ut] = 0;
    exact_[ut] = 0;
    if (!pending_flag_[ut]) {
      pending_flag_[ut] = 1;
      pending_.push_back(t);
    }
  }

  template <bool J>
  void split_triangle(int t, int p) {
    const int a = vertex_of_[3 * t], b = vertex_of_[3 * t + 1], c = vertex_of_[3 * t + 2];
    const int t_ab = twin_[3 * t], t_bc = twin_[3 * t + 1], t_ca = twin_[3 * t + 2];
    const int t1 = new_triangle(), t2 = new_triangle();
    set_triangle<J>(t, a, b, p, t_ab, 3 * t1 + 2, 3 * t2 + 1);
    set_triangle<J>(t1, b, c, p, t_bc, 3 * t2 + 2, 3 * t + 1);
    set_triangle<J>(t2, c, a, p, t_ca, 3 * t + 2, 3 * t1 + 1);
    legalize_from<J>(3 * t, 3 * t1, 3 * t2);
  }

  /// p lies on halfedge e (a -> b) of triangle (a, b, c).
  template <bool J>
  void split_edge(int e, int p) {
    const int t = e / 3;
    const int a = vertex_of_[e], b = vertex_of_[next(e)], c = vertex_of_[prev(e)];
    const int t_bc = twin_[next(e)], t_ca = twin_[prev(e)];
    const int g = twin_[e];
    if (g < 0) {  // on the hull: two triangles
      const int t1 = new_triangle();
      set_triangle<J>(t, c, a, p, t_ca, -1, 3 * t1 + 1);
      set_triangle<J>(t1, b, c, p, t_bc, 3 * t + 2, -1);
      legalize_from<J>(3 * t, 3 * t1);
      return;
    }
    const int u = g / 3;  // (b, a, d)
    const int d = vertex_of_[prev(g)];
    const int t_ad = twin_[next(g)], t_db = twin_[prev(g)];
    const int t2 = new_triangle(), t3 = new_triangle();
    set_triangle<J>(t, c, a, p, t_ca, 3 * u + 2, 3 * t2 + 1);
    set_triangle<J>(t2, b, c, p, t_bc, 3 * t + 2, 3 * t3 + 1);
    set_triangle<J>(u, a, d, p, t_ad, 3 * t3 + 2, 3 * t + 1);
    set_triangle<J>(t3, d, b, p, t_db, 3 * t2 + 2, 3 * u + 1);
    legalize_from<J>(3 * t, 3 * t2, 3 * u, 3 * t3);
  }

  /// The scan of triangle t, from its stored result when that is current.
  template <bool J = false>
  [[gnu::always_inline]] Scan scan_of(int t) {
    const auto ut = static_cast<std::size_t>(t);
    if (!scanned_[ut]) {
      const Scan s = scan(vertex_of_[3 * t], vertex_of_[3 * t + 1], vertex_of_[3 * t + 2]);
      store<J>(t, s);
    }
    return {error_[ut], candidate_[ut], true};
  }
  template <bool J = false>
  void store(int t, const Scan& s) {
    if constexpr (J) note(t);
    const auto ut = static_cast<std::size_t>(t);
    error_[ut] = s.error;
    candidate_[ut] = s.pixel;
    scanned_[ut] = 1;
  }

  /// Checks the edges opposite the new vertex, each of them the first halfedge of its triangle
  /// (so the new vertex is the triangle's third corner), flipping where the rule says. Every
  /// flip gives the new vertex one more edge and none is ever removed, so this ends after at most
  /// as many flips as there are vertices, whatever the rule decides.
  template <bool J = false, typename... Halfedges>
  void legalize_from(Halfedges... edges) {
    (stack_.push_back(edges), ...);
    while (!stack_.empty()) {
      const int h = stack_.back();
      stack_.pop_back();
      legalize<J>(h);
    }
  }

  template <bool J>
  void legalize(int h) {
    const int g = twin_[h];
    if (g < 0) return;
    const int t = h / 3, u = g / 3;
    const int x = vertex_of_[h], y = vertex_of_[next(h)], p = vertex_of_[prev(h)];
    const int q = vertex_of_[prev(g)];
    const Wide circle = in_circle(x, y, p, q);
    Scan first, second;  // of the flipped triangles (x, q, p) and (q, y, p)
    if (circle <= 0) {   // the Delaunay rule allows the edge; it may still not be the better one
      if (circle < 0 && rule_ == ErrorMeshTriangulation::Delaunay) return;
      if (orient(x, q, p) <= 0 || orient(q, y, p) <= 0) return;  // not a convex quadrilateral
      const Scan scan_t = scan_of<J>(t), scan_u = scan_of<J>(u);
      const double current = std::max(scan_t.error, scan_u.error);
      // Most flips are refused at the pixels that are the worst now: the flipped planes often do
      // no better there (never on the quadrilateral's outer edges, where the interpolation does
      // not depend on the diagonal), and a look at two pixels spares a scan of it. A flip must
      // do strictly better, or as well on a cocircular tie.
      for (const int pixel : {scan_t.pixel, scan_u.pixel}) {
        if (pixel < 0) continue;
        const double e = flipped_error_at(x, y, p, q, pixel);
        if (e > current || (e == current && circle < 0)) return;
      }
      first = scan(x, q, p, current);
      if (!first.complete) return;
      second = scan(q, y, p, current);
      if (!second.complete) return;
      const double flipped = std::max(first.error, second.error);
      const bool better = flipped < current || (circle == 0 && flipped == current &&
                                                std::abs(z_[p] - z_[q]) < std::abs(z_[x] - z_[y]));
      if (!better) return;
    }
    const int t_xq = twin_[next(g)], t_qy = twin_[prev(g)];
    const int t_yp = twin_[next(h)], t_px = twin_[prev(h)];
    set_triangle<J>(t, x, q, p, t_xq, 3 * u + 2, t_px);
    set_triangle<J>(u, q, y, p, t_qy, t_yp, 3 * t + 1);
    if (circle <= 0) {  // scanned above
      store<J>(t, first);
      store<J>(u, second);
    }
    stack_.push_back(3 * t);
    stack_.push_back(3 * u);
  }

  /// |plane - height| at `pixel` (in the quadrilateral x, q, y, p) after flipping diagonal x-y to
  /// p-q: on the plane of (x, q, p) or of (q, y, p), whichever triangle holds it.
  double flipped_error_at(int x, int y, int p, int q, int pixel) const {
    const Int px = pixel % width_, py = height_ - 1 - pixel / width_;
    const auto uq = static_cast<std::size_t>(q), up = static_cast<std::size_t>(p);
    const Int side = Int{x_[up] - x_[uq]} * (py - y_[uq]) - Int{y_[up] - y_[uq]} * (px - x_[uq]);
    return std::abs(plane_at(side >= 0 ? x : y, q, p, px, py) -
                    height_at(static_cast<std::size_t>(pixel)));
  }
  double plane_at(int a, int b, int c, Int px, Int py) const {
    const auto ua = static_cast<std::size_t>(a), ub = static_cast<std::size_t>(b),
               uc = static_cast<std::size_t>(c);
    const double e1x = x_[ub] - x_[ua], e1y = y_[ub] - y_[ua], e2x = x_[uc] - x_[ua],
                 e2y = y_[uc] - y_[ua];
    const double dz1 = z_[ub] - z_[ua], dz2 = z_[uc] - z_[ua];
    const double det = e1x * e2y - e2x * e1y;
    const double gx = (dz1 * e2y - dz2 * e1y) / det, gy = (dz2 * e1x - dz1 * e2x) / det;
    return z_[ua] + gx * static_cast<double>(px - x_[ua]) + gy * static_cast<double>(py - y_[ua]);
  }

  /// Largest |plane - height| over the pixel centres in the closed triangle (a, b, c), its
  /// corners excluded (no other vertex lies in it); stops early (complete = false) once a pixel's
  /// error exceeds `limit`. The rows are searched in single precision (unless `exact`), then the
  /// worst row in double: the error is exact at the pixel found, but another pixel may be worse
  /// by the single-precision rounding (about 1e-7 of the heights); rescan_exactly settles that
  /// before the bound is trusted.
  Scan scan(int a, int b, int c, double limit = HUGE_VAL, bool exact = false) const {
    const int v[3] = {a, b, c};
    Int px[3], py[3];
    for (int k = 0; k < 3; ++k) {
      px[k] = x_[static_cast<std::size_t>(v[k])];
      py[k] = y_[static_cast<std::size_t>(v[k])];
    }
    const double za = z_[static_cast<std::size_t>(a)];
    const Int det = (px[1] - px[0]) * (py[2] - py[0]) - (px[2] - px[0]) * (py[1] - py[0]);
    if (det <= 0) return {};
    const double dz1 = z_[static_cast<std::size_t>(b)] - za,
                 dz2 = z_[static_cast<std::size_t>(c)] - za;
    ScanPlane plane;
    plane.z0 = za;
    plane.gx =
        (dz1 * static_cast<double>(py[2] - py[0]) - dz2 * static_cast<double>(py[1] - py[0])) /
        static_cast<double>(det);
    plane.gy =
        (dz2 * static_cast<double>(px[1] - px[0]) - dz1 * static_cast<double>(px[2] - px[0])) /
        static_cast<double>(det);
    plane.x0 = px[0];
    plane.y0 = py[0];
    const double gx = plane.gx;
    const TriangleRows rows(px, py, first_column_, last_column_);
    const std::size_t corners[3] = {pixel_of(a), pixel_of(b), pixel_of(c)};
    auto find_worst = [&](std::size_t start, int n, double z0, Scan& found) {
      for (int i = 0; i < n; ++i) {
        const std::size_t pixel = start + static_cast<std::size_t>(i);
        if (pixel == corners[0] || pixel == corners[1] || pixel == corners[2]) continue;
        const double e = std::abs(z0 + gx * i - height_at(pixel));
        if (e > found.error) {
          found.error = e;
          found.pixel = static_cast<int>(pixel);
        }
      }
    };
    // The largest error, row by row in a vectorised pass that does not skip the corners (their
    // error is rounding); then where it is, in a scalar pass over the row that holds it.
    const WorstRow worst =
        exact ? (exact_floats_
                     ? detail::worst_row_in_double(lanes_, exact_floats_, width_, height_, rows,
                                                   plane, limit)
                     : detail::worst_row_in(lanes_, heights_, width_, height_, rows, plane, limit))
              : detail::worst_row_in(lanes_, coarse_, width_, height_, rows, plane, limit,
                                     exact_floats_ ? nullptr : heights_);
    Scan result;
    result.complete = worst.complete;
    if (worst.error == 0) return result;
    find_worst(worst.start, worst.count, worst.z, result);
    if (!result.complete ||
        (exact ? result.error == worst.error : result.error >= 0.5 * worst.error))
      return result;
    // The largest error was a corner's rounding: the plane fits the whole triangle to rounding.
    // Which other pixel is worst is still asked for (a bound of 1e-300 must end with every pixel
    // a vertex), so look at every row, corners excluded.
    result = Scan{};
    rows.for_each([&](Int y, Int lo, Int hi) {
      const double z0 =
          za + gx * static_cast<double>(lo - px[0]) + plane.gy * static_cast<double>(y - py[0]);
      find_worst(static_cast<std::size_t>(height_ - 1 - y) * width_ + lo,
                 static_cast<int>(hi - lo) + 1, z0, result);
      return true;
    });
    return result;
  }

  // The journal's work, out of line.
  [[gnu::noinline]] void begin_journal() {
    marks_.push_back({journal_.size(), x_.size(), triangle_count()});
    base_triangles_ = static_cast<int>(triangle_count());
  }
  /// Triangle t and its neighbours across `twins` (halfedges, -1 for none).
  [[gnu::noinline]] void note(int t, const int (&twins)[3]) {
    note(t);
    for (const int g : twins)
      if (g >= 0) note(g / 3);
  }
  /// Keeps triangle t as it was before this insertion, unless it is new or already kept.
  [[gnu::noinline]] void note(int t) {
    const auto ut = static_cast<std::size_t>(t);
    if (t >= base_triangles_) return;
    // Already kept by this insertion? It keeps a dozen or so: a look is cheaper than a stamp per
    // triangle, which cost the loop without a journal its inlining.
    for (std::size_t e = marks_.back().journal; e < journal_.size(); ++e)
      if (journal_[e].triangle == t) return;
    Record r;
    for (int k = 0; k < 3; ++k) {
      r.corners[k] = vertex_of_[3 * ut + k];
      r.twins[k] = twin_[3 * ut + k];
    }
    r.triangle = t;
    r.error = error_[ut];
    r.candidate = candidate_[ut];
    r.scanned = scanned_[ut];
    r.exact = exact_[ut];
    journal_.push_back(r);
  }

  /// Scans what changed and brings the heap up to date.
  template <bool J = false>
  void flush() {
    for (int t : pending_) {
      const auto ut = static_cast<std::size_t>(t);
      pending_flag_[ut] = 0;
      scan_of<J>(t);
      if (candidate_[ut] >= 0 && error_[ut] > 0)
        heap_update(t);
      else
        heap_remove(t);
    }
    pending_.clear();
  }

  // An indexed binary max-heap of triangles by error (then lower index first, so the order does
  // not depend on the heap's history).
  // Its keys are copies of the errors made when a triangle is sifted: errors change in legalize
  // before their triangles are sifted, and sifting one at a time needs the others' keys to be
  // those the heap was ordered by.
  bool above(int s, int t) const {
    const double es = heap_key_[static_cast<std::size_t>(s)],
                 et = heap_key_[static_cast<std::size_t>(t)];
    return es > et || (es == et && s < t);
  }
  void heap_place(std::size_t i, int t) {
    heap_[i] = t;
    heap_position_[static_cast<std::size_t>(t)] = static_cast<int>(i);
  }
  void heap_sift(std::size_t i) {
    const int t = heap_[i];
    while (i > 0 && above(t, heap_[(i - 1) / 2])) {
      heap_place(i, heap_[(i - 1) / 2]);
      i = (i - 1) / 2;
    }
    for (;;) {
      std::size_t child = 2 * i + 1;
      if (child >= heap_.size()) break;
      if (child + 1 < heap_.size() && above(heap_[child + 1], heap_[child])) ++child;
      if (!above(heap_[child], t)) break;
      heap_place(i, heap_[child]);
      i = child;
    }
    heap_place(i, t);
  }
  void heap_update(int t) {
    heap_key_[static_cast<std::size_t>(t)] = error_[static_cast<std::size_t>(t)];
    int& position = heap_position_[static_cast<std::size_t>(t)];
    if (position < 0) {
      heap_.push_back(t);
      position = static_cast<int>(heap_.size()) - 1;
    }
    heap_sift(static_cast<std::size_t>(position));
  }
  void heap_remove(int t) {
    int& position = heap_position_[static_cast<std::size_t>(t)];
    if (position < 0) return;
    const auto i = static_cast<std::size_t>(position);
    position = -1;
    const int last = heap_.back();
    heap_.pop_back();
    if (i < heap_.size()) {
      heap_place(i, last);
      heap_sift(i);
    }
  }

  const double* heights_;
  const float* coarse_;        // the heights in single precision, for the scans' first pass
  const float* exact_floats_;  // coarse_ if it holds every height exactly, else null
  int width_, height_;
  int first_column_, last_column_;
  ErrorMeshTriangulation rule_;
  detail::ScanLanes lanes_;
  std::vector<int> x_, y_;  // vertex coordinates: column, and row counted up
  std::vector<double> z_;
  std::vector<int> vertex_of_, twin_;     // per halfedge
  std::vector<double> error_, heap_key_;  // per triangle, with its candidate pixel
  std::vector<int> candidate_, heap_position_;
  std::vector<std::uint8_t> scanned_, exact_, pending_flag_;
  std::vector<int> pending_, heap_, stack_;
  std::size_t insertions_ = 0;
  // The journal (insert_worst(true)): each insertion's first change of each older triangle keeps
  // what the triangle was; marks_[i] says where insertion first_marked_ + i began. Heap
  // positions and keys are not kept: undo_to builds the heap anew.
  struct Record {
    int corners[3], twins[3];
    int triangle, candidate;
    double error;
    std::uint8_t scanned, exact;
  };
  struct Mark {
    std::size_t journal, vertices, triangles;
  };
  int base_triangles_ = 0;  // the triangles before the current insertion
  std::vector<Record> journal_;
  std::vector<Mark> marks_;
  std::size_t first_marked_ = 1;
};

}  // namespace

namespace {

/// Runs work(0) and work(1) at once, the second on a thread of its own, and returns true once
/// both have (an exception from either is rethrown); returns false, having run neither, if no
/// thread is to be had (work that waits for the other's must not run in turn).
template <typename Work>
bool on_two_threads(Work&& work) {
  std::exception_ptr failure;
  std::thread other;
  try {
    other = std::thread([&] {
      try {
        work(1);
      } catch (...) {
        failure = std::current_exception();
      }
    });
  } catch (const std::system_error&) {
    return false;
  }
  try {
    work(0);
  } catch (...) {
    other.join();
    throw;
  }
  other.join();
  if (failure) std::rethrow_exception(failure);
  return true;
}

/// Runs work(0) and work(1), the second on a thread of its own when `two` (else both in turn on
/// this one), and returns once both have; an exception from either is rethrown. A std::thread
/// rather than OpenMP: libgomp's idle threads spin for milliseconds after a parallel region and
/// at its closing barrier, which on a loaded machine took 15% of a 1024 px run's CPU time (0.224
/// s against 0.189 s with OMP_WAIT_POLICY=passive); a join sleeps.
template <typename Work>
void in_two(bool two, Work&& work) {
  if (two && on_two_threads(work)) return;
  work(0);
  work(1);
}

/// Whether the meshing may take a second thread: OpenMP's thread count says (1 by
/// OMP_NUM_THREADS=1 or omp_set_num_threads), as for the rest of the library.
bool second_thread() { return omp_get_max_threads() > 1; }

/// Greedy insertion until the bound or the budget; `progress` may be empty.
/// `rounding`: a bound of twice the single-precision scans' rounding of an error.
std::size_t refine(GreedyMesher& mesher, const ErrorMeshOptions& options,
                   const ProgressCallback& progress, double rounding) {
  // Progress: the larger of the share of the triangle budget used and the share of the way,
  // in log(error), from the first error down to the bound; reported in steps of about 1%.
  const double first_error = mesher.worst_error();
  double reported = 0;
  auto report_progress = [&](double error) {
    if (!progress) return;
    double f = 0;
    if (options.max_triangles > 0)
      f = static_cast<double>(mesher.triangle_count()) / static_cast<double>(options.max_triangles);
    if (options.max_error > 0 && first_error > options.max_error && error > 0)
      f = std::max(f, std::log(first_error / error) / std::log(first_error / options.max_error));
    f = std::clamp(f, 0.0, 0.99);
    if (f >= reported + 0.01) {
      reported = f;
      progress("error mesh", f);
    }
  };
  std::size_t insertions = 0;
  // Until the bound holds on the exact errors: a triangle the single-precision scans put within
  // it by rounding is refined further (rarely more than a few insertions).
  for (;;) {
    while (!mesher.empty()) {
      const double error = mesher.worst_error();
      if (options.max_error > 0 && error <= options.max_error) break;
      if (options.max_triangles > 0 && mesher.triangle_count() >= options.max_triangles) break;
      mesher.insert_worst();
      ++insertions;
      if ((insertions & 1023) == 0) report_progress(error);
    }
    // Without a bound, or with the budget spent, no insertion follows: only the worst
    // error is still wanted.
    if (!(options.max_error > 0) ||
        (options.max_triangles > 0 && mesher.triangle_count() >= options.max_triangles))
      mesher.rescan_exactly_last(rounding);
    else
      mesher.rescan_exactly();
    const bool within = !(options.max_error > 0) || mesher.worst_error() <= options.max_error;
    const bool full = options.max_triangles > 0 && mesher.triangle_count() >= options.max_triangles;
    if (within || full || mesher.empty()) break;
  }
  return insertions;
}

/// The column that splits the meshing's work about in half: where the running sum of sqrt|h''|
/// over the columns (greedy insertion places vertices about that densely) reaches its middle,
/// kept within the middle half of the image. Every fourth row is enough for that.
int seam_column(std::span<const double> heights, int width, int height) {
  std::vector<double> work(static_cast<std::size_t>(width), 0.0);
  // Half the columns a thread, each column's sum in row order as on one thread.
  in_two(second_thread(), [&](int half) {
    const int from = half == 0 ? 1 : width / 2, to = half == 0 ? width / 2 : width - 1;
    for (int r = 1; r + 1 < height; r += 4) {
      const double* row = heights.data() + static_cast<std::size_t>(r) * width;
      for (int c = from; c < to; ++c) {
        const double dxx = row[c - 1] - 2 * row[c] + row[c + 1];
        const double dyy = row[c - width] - 2 * row[c] + row[c + width];
        work[static_cast<std::size_t>(c)] += std::sqrt(std::abs(dxx) + std::abs(dyy));
      }
    }
  });
  double total = 0;
  for (const double w : work) total += w;
  const int lo = width / 4, hi = width - 1 - width / 4;
  double running = 0;
  for (int c = 0; c < width; ++c) {
    running += work[static_cast<std::size_t>(c)];
    if (running >= 0.5 * total) return std::clamp(c, lo, hi);
  }
  return std::clamp(width / 2, lo, hi);
}

/// The rows (counted up) of the seam's vertices: the column's heights simplified to `bound` as
/// a polyline (split each span at its worst pixel, as greedy insertion does in one dimension),
/// the ends included, in increasing order; `error`: the largest error left on the column.
std::vector<int> seam_rows(std::span<const double> heights, int width, int height, int column,
                           double bound, double& error) {
  const auto h = [&](int row_up) {
    return heights[static_cast<std::size_t>(height - 1 - row_up) * width + column];
  };
  std::vector<int> rows = {0, height - 1};
  std::vector<std::array<int, 2>> spans = {{0, height - 1}};
  while (!spans.empty()) {
    const auto [a, b] = spans.back();
    spans.pop_back();
    double worst = 0;
    int at = -1;
    for (int y = a + 1; y < b; ++y) {
      const double t = static_cast<double>(y - a) / static_cast<double>(b - a);
      const double e = std::abs(h(a) + (h(b) - h(a)) * t - h(y));
      if (e > worst) {
        worst = e;
        at = y;
      }
    }
    if (at < 0 || worst <= bound) {
      error = std::max(error, worst);
      continue;
    }
    rows.push_back(at);
    spans.push_back({a, at});
    spans.push_back({at, b});
  }
  std::sort(rows.begin(), rows.end());
  return rows;
}

/// The rows (counted up) of `count` seam vertices, the ends included (fewer if the column is
/// exact with fewer): the column's heights as a polyline, each time split at the worst pixel of
/// the worst span (the one-dimensional greedy insertion), in increasing order; `error`: the
/// largest error left on the column.
std::vector<int> seam_rows_by_count(std::span<const double> heights, int width, int height,
                                    int column, std::size_t count, double& error) {
  const auto h = [&](int row_up) {
    return heights[static_cast<std::size_t>(height - 1 - row_up) * width + column];
  };
  struct Span {
    double error;
    int a, b, at;
  };
  const auto span = [&](int a, int b) {
    Span s{0, a, b, -1};
    for (int y = a + 1; y < b; ++y) {
      const double t = static_cast<double>(y - a) / static_cast<double>(b - a);
      const double e = std::abs(h(a) + (h(b) - h(a)) * t - h(y));
      if (e > s.error) {
        s.error = e;
        s.at = y;
      }
    }
    return s;
  };
  // The worst span first, the lower one of equals.
  const auto after = [](const Span& s, const Span& t) {
    return s.error < t.error || (s.error == t.error && s.a > t.a);
  };
  std::vector<int> rows = {0, height - 1};
  std::vector<Span> spans = {span(0, height - 1)};
  while (rows.size() < count && spans.front().at >= 0) {
    std::pop_heap(spans.begin(), spans.end(), after);
    const Span s = spans.back();
    spans.pop_back();
    rows.push_back(s.at);
    for (const Span& part : {span(s.a, s.at), span(s.at, s.b)}) {
      spans.push_back(part);
      std::push_heap(spans.begin(), spans.end(), after);
    }
  }
  error = std::max(error, spans.front().error);
  std::sort(rows.begin(), rows.end());
  return rows;
}

/// The seam's vertices for a budget of `budget` triangles: about as many as the budget's mesh
/// has edges across a column of an even mesh (half the budget in vertices over width x height,
/// sqrt(V height / width) of them along a column), times 1.5 so that the seam is rarely the
/// worst place. On the armadillo, dragon, Lucy and Nefertiti at 1024 px and budgets of 50k and
/// 250k its largest error was 5-40 times below the mesh's (fewer would do; it is about a
/// hundredth of the budget).
std::size_t seam_count_for_budget(std::size_t budget, int width, int height) {
  const double along = std::sqrt(0.5 * static_cast<double>(budget) * height / width);
  return std::clamp<std::size_t>(static_cast<std::size_t>(std::lround(1.5 * along)), 2,
                                 static_cast<std::size_t>(height));
}

/// A triangle budget shared by two pieces beside a fixed seam: the greedy insertion over both
/// at once, which inserts into the piece whose worst error is the larger (the first piece on a
/// tie) until the two have the budget between them. Insertions in one piece change nothing in
/// the other, so each piece inserts what it would alone, and the whole is the merge of the two
/// pieces' own greedy sequences by their worst errors. On two threads each piece runs ahead of
/// the merge by up to kAhead insertions, keeping what each changes; the merge, made by whichever
/// piece has news, says how far each piece's insertions are certain, and at the end the insertions
/// past the merge's count are taken back. The meshes are those of one thread, the same bytes.
/// kAhead: about 12 ms of insertions at 1024 px, so that a piece goes on while the other's thread
/// waits for a core (256, 1024, 8192 and 65536 took 0.22-0.27 s alike, the noise between runs).
/// Returns each piece's insertions. `pieces`: two; `pixels`: the image's.
constexpr std::size_t kAhead = 4096;
std::array<std::size_t, 2> refine_budget_in_two(GreedyMesher* pieces, std::size_t budget,
                                                std::size_t pixels, bool two,
                                                const ProgressCallback& progress) {
  std::array<std::size_t, 2> count = {0, 0};
  double reported = 0;
  auto report_progress = [&](std::size_t triangles) {
    const double f = std::min(0.99, static_cast<double>(triangles) / static_cast<double>(budget));
    if (progress && f >= reported + 0.01) {
      reported = f;
      progress("error mesh", f);
    }
  };
  // A piece's key: its worst error, or -1 once it has nothing left to insert.
  const auto key = [](const GreedyMesher& m) { return m.empty() ? -1.0 : m.worst_error(); };
  const auto in_turn = [&] {
    for (;;) {
      const std::size_t triangles = pieces[0].triangle_count() + pieces[1].triangle_count();
      if (triangles >= budget) break;
      const double a = key(pieces[0]), b = key(pieces[1]);
      if (a < 0 && b < 0) break;
      const int k = a >= b ? 0 : 1;
      pieces[k].insert_worst();
      if ((++count[static_cast<std::size_t>(k)] & 1023) == 0) report_progress(triangles);
    }
    return count;
  };
  if (!two) return in_turn();

  // Each piece's record: after n insertions, its key and its triangles; `published` entries.
  struct Record {
    std::unique_ptr<double[]> key;
    std::unique_ptr<std::size_t[]> triangles;
    std::atomic<std::size_t> published{0};
  };
  Record records[2];
  // Each insertion adds a triangle and a pixel, and a piece stops before it alone has the budget.
  const std::size_t entries = std::min(budget, pixels) + 2;
  for (Record& r : records) {
    r.key.reset(new double[entries]);
    r.triangles.reset(new std::size_t[entries]);
  }
  std::mutex merging;
  std::size_t merged[2] = {0, 0};  // under `merging`
  std::atomic<std::size_t> certain[2] = {0, 0};
  std::atomic<int> state{0};  // 1: the merge has its counts; 2: a piece failed
  // Where the merge waits: (count << 1) | piece, waiting for that piece's insertion count + 1,
  // which is then certain (a piece need not journal it).
  constexpr std::uint64_t kNowhere = ~std::uint64_t{0};
  std::atomic<std::uint64_t> waiting_at{kNowhere};
  std::atomic<unsigned> epoch{0};
  std::atomic<std::size_t> merged_triangles{0};
  const auto advance = [&] {
    const std::lock_guard<std::mutex> hold(merging);
    bool moved = false;
    while (state.load(std::memory_order_relaxed) == 0) {
      const std::size_t p0 = records[0].published.load(std::memory_order_acquire),
                        p1 = records[1].published.load(std::memory_order_acquire);
      if (p0 == 0 || p1 == 0) break;
      const std::size_t i = merged[0], j = merged[1];
      const std::size_t triangles = records[0].triangles[i] + records[1].triangles[j];
      const double a = records[0].key[i], b = records[1].key[j];
      if (triangles >= budget || (a < 0 && b < 0)) {
        state.store(1, std::memory_order_relaxed);
        moved = true;
        break;
      }
      const int k = a >= b ? 0 : 1;
      if ((k == 0 ? p0 : p1) <= merged[k] + 1) {  // its next insertion is not made yet
        waiting_at.store((std::uint64_t{merged[k]} << 1) | static_cast<unsigned>(k),
                         std::memory_order_relaxed);
        break;
      }
      ++merged[k];
      certain[k].store(merged[k], std::memory_order_relaxed);
      merged_triangles.store(triangles, std::memory_order_relaxed);
      moved = true;
    }
    if (moved) {
      epoch.fetch_add(1, std::memory_order_release);
      epoch.notify_all();
    }
  };
  const bool started = on_two_threads([&](int k) {
    GreedyMesher& m = pieces[k];
    Record& r = records[k];
    const auto publish = [&] {
      const std::size_t n = m.insertions();
      r.key[n] = key(m);
      r.triangles[n] = m.triangle_count();
      r.published.store(n + 1, std::memory_order_release);
    };
    try {
      publish();
      for (;;) {
        const unsigned seen = epoch.load(std::memory_order_acquire);
        if (state.load(std::memory_order_acquire) != 0) break;
        const std::size_t done = m.insertions();
        // The merge waits for this piece's next insertion: it is certain, and all before it.
        const bool next_certain = waiting_at.load(std::memory_order_relaxed) ==
                                  ((std::uint64_t{done} << 1) | static_cast<unsigned>(k));
        const std::size_t sure = next_certain ? done : certain[k].load(std::memory_order_relaxed);
        m.keep(sure);
        if (m.empty() || m.triangle_count() >= budget || done - sure >= kAhead) {
          advance();  // what this piece has told may be what the merge waits for
          if (epoch.load(std::memory_order_acquire) == seen) epoch.wait(seen);
          continue;
        }
        m.insert_worst(!next_certain);
        publish();
        if (next_certain || (m.insertions() & 15) == 0) advance();
        if (k == 0 && (m.insertions() & 1023) == 0)
          report_progress(merged_triangles.load(std::memory_order_relaxed));
      }
    } catch (...) {
      state.store(2);
      epoch.fetch_add(1);
      epoch.notify_all();
      throw;
    }
  });
  if (!started) return in_turn();  // nothing done yet
  for (int k = 0; k < 2; ++k) {
    pieces[k].undo_to(merged[k]);
    count[static_cast<std::size_t>(k)] = merged[k];
  }
  return count;
}

/// The pieces' triangles as one mesh: vertices at pixel centres (x right, y up), the first
/// piece's in insertion order, then each further piece's that are not already there (those on
/// the seam column, which the pieces share; -1 without one); triangles counter-clockwise, sorted.
ReliefMesh joined_mesh(const std::vector<const GreedyMesher*>& pieces, int seam, int height,
                       bool cutout, const std::vector<std::uint8_t>* foreground) {
  std::vector<std::array<double, 3>> points;
  std::vector<std::array<int, 3>> faces;
  // The seam's vertices by row: only they are shared (no scan reaches the seam, so no insertion
  // lies on it), and a map of every pixel took 2.5 ms at 1024 px.
  std::vector<int> on_seam(seam >= 0 ? static_cast<std::size_t>(height) : 0, -1);
  for (std::size_t piece = 0; piece < pieces.size(); ++piece) {
    const GreedyMesher& m = *pieces[piece];
    std::vector<int> index(m.vertex_count());
    for (std::size_t v = 0; v < m.vertex_count(); ++v) {
      const int iv = static_cast<int>(v);
      if (m.column_of(iv) == seam) {
        int& shared = on_seam[static_cast<std::size_t>(m.row_up_of(iv))];
        if (shared >= 0) {
          index[v] = shared;
          continue;
        }
        shared = static_cast<int>(points.size());
      }
      index[v] = static_cast<int>(points.size());
      points.push_back({m.column_of(iv) + 0.5, m.row_up_of(iv) + 0.5, m.height_of(iv)});
    }
    for (std::size_t t = 0; t < m.triangle_count(); ++t) {
      std::array<int, 3> f = {m.corner(t, 0), m.corner(t, 1), m.corner(t, 2)};
      if (cutout && foreground) {
        bool object = false;
        for (const int v : f) object |= (*foreground)[m.pixel_of(v)] != 0;
        if (!object) continue;
      }
      for (int& v : f) v = index[static_cast<std::size_t>(v)];
      std::rotate(f.begin(), std::min_element(f.begin(), f.end()), f.end());
      faces.push_back(f);
    }
  }
  // Sorted by the first corner with a counting sort, then each vertex's few triangles among
  // themselves: the order std::sort gives, in 1 ms at 1024 px where std::sort took 5.
  std::vector<int> first(points.size() + 1, 0);
  for (const std::array<int, 3>& f : faces) ++first[static_cast<std::size_t>(f[0]) + 1];
  for (std::size_t v = 0; v < points.size(); ++v) first[v + 1] += first[v];
  std::vector<int> at(first.begin(), first.end() - 1);
  std::vector<std::array<int, 3>> sorted(faces.size());
  for (const std::array<int, 3>& f : faces)
    sorted[static_cast<std::size_t>(at[static_cast<std::size_t>(f[0])]++)] = f;
  for (std::size_t v = 0; v < points.size(); ++v)
    std::sort(sorted.begin() + first[v], sorted.begin() + first[v + 1]);
  ReliefMesh mesh;
  mesh.vertices.resize(static_cast<Eigen::Index>(points.size()), 3);
  for (std::size_t v = 0; v < points.size(); ++v)
    mesh.vertices.row(static_cast<Eigen::Index>(v)) << points[v][0], points[v][1], points[v][2];
  mesh.triangles.resize(static_cast<Eigen::Index>(sorted.size()), 3);
  for (std::size_t f = 0; f < sorted.size(); ++f)
    for (int k = 0; k < 3; ++k) mesh.triangles(static_cast<Eigen::Index>(f), k) = sorted[f][k];
  return mesh;
}

}  // namespace

ReliefMesh error_driven_mesh(std::span<const double> heights, int width, int height,
                             const ErrorMeshOptions& options, ErrorMeshReport* report,
                             const std::vector<std::uint8_t>* foreground) {
  const auto start = std::chrono::steady_clock::now();
  if (width < 2 || height < 2 || heights.size() != static_cast<std::size_t>(width) * height)
    throw InvalidInputError("error_driven_mesh: heights must have width * height values");
  if (width >= (1 << 30) || height >= (1 << 30))
    throw InvalidInputError("error_driven_mesh: a side of 2^30 pixels or more");
  if (!(options.max_error > 0) && options.max_triangles == 0)
    throw InvalidInputError("error-driven meshing needs a largest error or a triangle budget");
  if (options.max_triangles != 0 && options.max_triangles < 2)
    throw InvalidInputError("the triangle budget must be at least 2 (got " +
                                std::to_string(options.max_triangles) + ")",
                            "triangles");
  if (options.pieces < 0 || options.pieces > 2)
    throw InvalidInputError("error mesh pieces must be 0 (automatic), 1 or 2 (got " +
                                std::to_string(options.pieces) + ")",
                            "pieces");
  const bool bound_only = options.max_error > 0 && options.max_triangles == 0;
  const bool budget_only = !(options.max_error > 0) && options.max_triangles > 0;
  // A budget's seam is its own share of the budget: the pieces start with twice its vertices'
  // triangles, so two pieces take a budget of at least 8 times that.
  const std::size_t seam_count =
      budget_only ? seam_count_for_budget(options.max_triangles, width, height) : 0;
  const bool budget_fits = budget_only && options.max_triangles >= 8 * seam_count;
  if (options.pieces == 2 && (!(bound_only || budget_fits) || width < 4))
    throw InvalidInputError(
        "an error mesh in two pieces needs a largest error or a triangle budget, not both, a "
        "budget of at least 8 triangles a seam vertex (" +
            std::to_string(8 * seam_count) + " here), and an image at least 4 pixels wide",
        "pieces");
  const int pieces =
      options.pieces != 0
          ? options.pieces
          : ((bound_only || budget_fits) && width >= 64 &&
                     static_cast<std::size_t>(width) * height >= kErrorMeshPiecesMinPixels
                 ? 2
                 : 1);

  // Pixels that are vertices are never candidates: their error is 0 up to rounding, and with a
  // bound below the rounding (1e-300) they were chosen again and again, each time growing the
  // lists (a 64 x 64 image took 1.6 GB and never finished). Every insertion now adds a new
  // pixel, so the loop ends after at most width * height of them.
  // The single-precision copy the scans search first, made by both threads and not zeroed first:
  // its first touches are most of its 1.5 ms at 1024 px.
  const std::size_t pixels = heights.size();
  const std::unique_ptr<float[]> coarse(new float[pixels]);
  bool exact[2] = {true, true};
  double largest[2] = {0, 0};  // |height|, for a budget's last rescan
  const bool budget = options.max_triangles > 0;
  in_two(second_thread() && pixels >= kErrorMeshPiecesMinPixels, [&](int half) {
    bool all = true;
    double top = 0;
    const std::size_t from = half == 0 ? 0 : pixels / 2, to = half == 0 ? pixels / 2 : pixels;
    for (std::size_t i = from; i < to; ++i) {
      coarse[i] = static_cast<float>(heights[i]);
      all &= static_cast<double>(coarse[i]) == heights[i];
    }
    if (budget)
      for (std::size_t i = from; i < to; ++i) top = std::max(top, std::abs(heights[i]));
    exact[half] = all;
    largest[half] = top;
  });
  const bool floats_exact = exact[0] && exact[1];
  // A scan's terms (plane, its step times the pixel, height) are at most 2 max|height| in size
  // and each of its five roundings in single precision at most 2^-24 of that: an error found in
  // single precision is within 9 2^-24 max|height| of the exact one (and the double scan's own
  // rounding is 2^-29 of that). Twice that, with room: 2^-17.
  const double rounding = std::ldexp(std::max(largest[0], largest[1]), -17);
  ErrorMeshReport local;
  ErrorMeshReport& rep = report ? *report : local;
  rep = ErrorMeshReport{};
  std::vector<GreedyMesher> meshers;
  int seam = -1;  // the column two pieces share
  if (pieces == 1) {
    meshers.emplace_back(heights, coarse.get(), floats_exact, width, height, options.triangulation,
                         0, width - 1);
    meshers[0].start();
  } else {
    // Two pieces beside a seam column whose vertices both take: each piece's scans stop short
    // of the seam, so no insertion ever splits it, and its pixels are within the bound by the
    // seam's own simplification (a budget: its share, seam_count_for_budget).
    const int column = seam_column(heights, width, height);
    seam = column;
    const std::vector<int> rows =
        budget_only ? seam_rows_by_count(heights, width, height, column, seam_count, rep.max_error)
                    : seam_rows(heights, width, height, column, options.max_error, rep.max_error);
    const int right = width - 1, top = height - 1;
    std::vector<std::array<int, 2>> left_polygon = {{0, 0}};
    for (const int y : rows) left_polygon.push_back({column, y});
    left_polygon.push_back({0, top});
    std::vector<std::array<int, 2>> right_polygon = {{right, 0}, {right, top}};
    for (auto y = rows.rbegin(); y != rows.rend(); ++y) right_polygon.push_back({column, *y});
    meshers.emplace_back(heights, coarse.get(), floats_exact, width, height, options.triangulation,
                         0, column - 1);
    meshers.emplace_back(heights, coarse.get(), floats_exact, width, height, options.triangulation,
                         column + 1, right);
    meshers[0].start_polygon(left_polygon);
    meshers[1].start_polygon(right_polygon);
  }
  std::vector<std::size_t> insertions(meshers.size(), 0);
  // One piece a thread; the pieces do not share anything they write, so the mesh does not
  // depend on the number of threads. Progress is the first piece's, told on the caller's thread.
  if (meshers.size() == 1) {
    insertions[0] = refine(meshers[0], options, options.progress, rounding);
  } else if (budget_only) {
    const std::array<std::size_t, 2> n = refine_budget_in_two(
        meshers.data(), options.max_triangles, pixels, second_thread(), options.progress);
    for (int k = 0; k < 2; ++k) {
      insertions[static_cast<std::size_t>(k)] = n[static_cast<std::size_t>(k)];
      meshers[static_cast<std::size_t>(k)].rescan_exactly_last(rounding);
    }
  } else {
    in_two(second_thread(), [&](int i) {
      insertions[static_cast<std::size_t>(i)] =
          refine(meshers[static_cast<std::size_t>(i)], options,
                 i == 0 ? options.progress : ProgressCallback{}, rounding);
    });
  }
  std::vector<const GreedyMesher*> parts;
  for (const GreedyMesher& m : meshers) {
    parts.push_back(&m);
    rep.max_error = std::max(rep.max_error, m.worst_error());
  }
  for (const std::size_t n : insertions) rep.insertions += n;
  rep.pieces = pieces;
  ReliefMesh mesh = joined_mesh(parts, seam, height, options.cutout, foreground);
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return mesh;
}

PlanarMesh planar_mesh_of(const ReliefMesh& height_field, const NormalImage& image) {
  const Eigen::Index n = height_field.vertices.rows();
  PlanarMesh planar;
  planar.vertices = height_field.vertices.leftCols<2>();
  planar.triangles = height_field.triangles;
  planar.normals.resize(n, 3);
  planar.fixed.resize(static_cast<std::size_t>(n));
  for (Eigen::Index v = 0; v < n; ++v) {
    const double x = planar.vertices(v, 0), y = planar.vertices(v, 1);
    const int c = static_cast<int>(std::floor(x)),
              r = static_cast<int>(std::floor(image.height - y));
    if (!(c >= 0 && r >= 0 && c < image.width && r < image.height))
      throw InvalidInputError("a vertex of the height field lies outside the image");
    const bool object = image.foreground[image.index(c, r)] != 0;
    planar.fixed[static_cast<std::size_t>(v)] = object ? 0 : 1;
    planar.normals.row(v) =
        object ? sample_normal(image, x, y).transpose() : Eigen::RowVector3d(0, 0, 1);
  }
  return planar;
}

}  // namespace basrelief
