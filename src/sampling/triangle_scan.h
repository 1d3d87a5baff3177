#pragma once
// The error mesher's inner loop (error_mesh.cpp): the pixel rows of a triangle, and the largest
// |plane - height| along each, a vector of pixels at a time. Here rather than in error_mesh.cpp so
// the tests can hold its pieces against brute force.
//
// At 1024 px most spans are a few pixels long, so what a row costs besides its pixels decides the
// speed: the bounds are stepped without a division or a branch (a carry taken by a branch was
// mispredicted about one row in two), a triangle's rows come in at most two phases with one
// bounding edge on each side (not the smaller of every edge's bound), and a short span is one
// vector with the lanes outside it masked off, not a loop of its own.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>

namespace basrelief::detail {

using ScanInt = std::int64_t;

/// floor(N / D) as N grows by a fixed step, without a division or a branch per step (D > 0).
struct FloorStep {
  ScanInt quotient = 0, remainder = 0, step_quotient = 0, step_remainder = 0, divisor = 1;
  void step() {
    quotient += step_quotient;
    remainder += step_remainder;
    const ScanInt carry = remainder >= divisor ? 1 : 0;
    quotient += carry;
    remainder -= divisor & -carry;
  }
};

/// The rows of a counter-clockwise triangle with integer corners (x right, y up; twice its area
/// > 0), each as the columns lo..hi of the pixel centres with every edge function
/// (b - a) x (point - a) >= 0, clipped to first_column..last_column. Bottom to top.
///
/// Each sloped edge bounds x on one side: going up (dy > 0) from above, x <= floor(N / dy);
/// going down from below, x >= -floor(N / -dy); N grows by dx a row. Two edges on one side meet
/// at the middle corner: below it the lower one is the tighter bound, above it the upper one
/// (the triangle is convex, and at the corner's row both give its column), so the rows are two
/// phases with one edge on each side.
class TriangleRows {
 public:
  TriangleRows(const ScanInt x[3], const ScanInt y[3], ScanInt first_column, ScanInt last_column)
      : first_column_(first_column), last_column_(last_column) {
    first_row_ = std::min({y[0], y[1], y[2]});
    last_row_ = std::max({y[0], y[1], y[2]});
    // Each edge's bound from the row of its lower end on, where it is that corner's column
    // exactly: only the step a row needs a division, in 32 bits (the corners are below 2^30).
    struct Bound {
      FloorStep walk;
      ScanInt from_row;
    };
    const auto from_lower_end = [](ScanInt column, ScanInt dx, ScanInt d, ScanInt row) {
      const auto dx32 = static_cast<std::int32_t>(dx), d32 = static_cast<std::int32_t>(d);
      std::int32_t q = dx32 / d32;
      if (dx32 % d32 != 0 && dx32 < 0) --q;
      Bound b;
      b.walk.quotient = column;
      b.walk.step_quotient = q;
      b.walk.step_remainder = dx - ScanInt{q} * d;
      b.walk.divisor = d;
      b.from_row = row;
      return b;
    };
    Bound uppers[2], lowers[2];
    int u = 0, l = 0;
    for (int k = 0; k < 3; ++k) {
      const int n = (k + 1) % 3;
      const ScanInt dy = y[n] - y[k], dx = x[n] - x[k];
      if (dy > 0)  // x <= floor(N / dy), N = dy x[k] at row y[k]
        uppers[u++] = from_lower_end(x[k], dx, dy, y[k]);
      else if (dy < 0)  // x >= -floor(N / -dy), N = -dy (-x[n]) at row y[n]
        lowers[l++] = from_lower_end(-x[n], dx, -dy, y[n]);
    }
    if (u == 2 && uppers[1].from_row < uppers[0].from_row) std::swap(uppers[0], uppers[1]);
    if (l == 2 && lowers[1].from_row < lowers[0].from_row) std::swap(lowers[0], lowers[1]);
    upper_ = uppers[0].walk;
    lower_ = lowers[0].walk;
    middle_row_ = last_row_;
    if (u == 2 || l == 2) {
      const Bound& second = u == 2 ? uppers[1] : lowers[1];
      middle_row_ = second.from_row;
      second_ = second.walk;
      second_.step();  // from the row above the middle corner
      second_is_upper_ = u == 2;
    }
  }

  /// Calls visit(row counted up, lo, hi) for each row with pixels, bottom to top, until it
  /// returns false; returns false if it did.
  template <typename Visit>
  [[gnu::always_inline]] bool for_each(Visit&& visit) const {
    FloorStep upper = upper_, lower = lower_;
    ScanInt y = first_row_;
    for (int phase = 0; phase < 2; ++phase) {
      const ScanInt end = phase == 0 ? middle_row_ : last_row_;
      for (; y <= end; ++y) {
        const ScanInt hi = std::min(last_column_, upper.quotient),
                      lo = std::max(first_column_, -lower.quotient);
        upper.step();
        lower.step();
        if (lo <= hi && !visit(y, lo, hi)) return false;
      }
      if (second_is_upper_)
        upper = second_;
      else
        lower = second_;
    }
    return true;
  }

 private:
  ScanInt first_column_, last_column_;
  ScanInt first_row_ = 0, middle_row_ = 0, last_row_ = 0;
  FloorStep upper_, lower_, second_;
  bool second_is_upper_ = false;
};

/// GCC's and Clang's vector extensions, W lanes of T: compiled for whatever the calling function
/// targets (SSE2, or AVX2 in a function marked so), with no intrinsics to tie them to one.
template <typename T, int W>
struct Lanes;
template <>
struct Lanes<float, 2> {  // floats to be widened to double's two lanes
  typedef float Values __attribute__((vector_size(8)));
};
template <>
struct Lanes<float, 4> {
  typedef float Values __attribute__((vector_size(16)));
  typedef std::int32_t Bits __attribute__((vector_size(16)));
  using Bit = std::int32_t;
};
template <>
struct Lanes<float, 8> {
  typedef float Values __attribute__((vector_size(32)));
  typedef std::int32_t Bits __attribute__((vector_size(32)));
  using Bit = std::int32_t;
};
template <>
struct Lanes<double, 2> {
  typedef double Values __attribute__((vector_size(16)));
  typedef std::int64_t Bits __attribute__((vector_size(16)));
  using Bit = std::int64_t;
};
template <>
struct Lanes<double, 4> {
  typedef double Values __attribute__((vector_size(32)));
  typedef std::int64_t Bits __attribute__((vector_size(32)));
  using Bit = std::int64_t;
};

/// max(0, max |z + g i - h[i]| over i < n) with h = values + start, for n >= 1; each term
/// computed as a scalar loop computes it (no fused multiply-add), so the maximum is the same to
/// the bit. W lanes at a time, or one (W = 1). The array holds at least 2 W values and the span
/// lies in it: the lanes read past the span on one side stay inside the array, masked off. The
/// values are stored as S (T, or float widened exactly to double T).
template <typename T, int W, typename S = T>
[[gnu::always_inline]] inline T span_max_error(const S* values, std::size_t start, int n, T z,
                                               T g) {
  const S* h = values + start;
  if constexpr (W == 1) {
    T worst = 0;
    for (int i = 0; i < n; ++i) {
      const T e = std::abs(z + g * static_cast<T>(i) - static_cast<T>(h[i]));
      worst = e > worst ? e : worst;
    }
    return worst;
  } else {
    using V = typename Lanes<T, W>::Values;
    using B = typename Lanes<T, W>::Bits;
    V index;  // 0, 1, ..., W - 1
    for (int k = 0; k < W; ++k) index[k] = static_cast<T>(k);
    const B magnitude = B{} + std::numeric_limits<typename Lanes<T, W>::Bit>::max();  // no sign
    // |plane - h| at at[k], index first + k (through a reference: a vector returned by value
    // would change the ABI where the function is not compiled for AVX)
    const auto error = [&](const S* at, T first, V& e) __attribute__((always_inline)) {
      V lanes;
      if constexpr (std::is_same_v<S, T>) {
        std::memcpy(&lanes, at, sizeof lanes);
      } else {
        typename Lanes<S, W>::Values stored;
        std::memcpy(&stored, at, sizeof stored);
        lanes = __builtin_convertvector(stored, V);
      }
      const V d = z + g * (index + first) - lanes;
      e = (V)((B)d & magnitude);
    };
    V worst = {}, e;
    if (n >= W) {
      int k = 0;
      for (; k + W <= n; k += W) {
        error(h + k, static_cast<T>(k), e);
        worst = e > worst ? e : worst;
      }
      if (k < n) {  // the last W, overlapping the ones before: a maximum does not mind
        error(h + n - W, static_cast<T>(n - W), e);
        worst = e > worst ? e : worst;
      }
    } else if (start + static_cast<std::size_t>(n) >= static_cast<std::size_t>(W)) {
      // The span ends the lanes; those before it are masked off.
      error(h + n - W, static_cast<T>(n - W), e);
      worst = (V)((B)e & (B)(index + static_cast<T>(n - W) >= 0));
    } else {  // the span starts them
      error(h, 0, e);
      worst = (V)((B)e & (B)(index < static_cast<T>(n)));
    }
    if constexpr (W == 8) {
      const V half = __builtin_shufflevector(worst, worst, 4, 5, 6, 7, 0, 1, 2, 3);
      worst = half > worst ? half : worst;
      const V quarter = __builtin_shufflevector(worst, worst, 2, 3, 0, 1, 6, 7, 4, 5);
      worst = quarter > worst ? quarter : worst;
    } else if constexpr (W == 4) {
      const V half = __builtin_shufflevector(worst, worst, 2, 3, 0, 1);
      worst = half > worst ? half : worst;
    }
    return worst[1] > worst[0] ? worst[1] : worst[0];
  }
}

/// A triangle's plane: z = z0 + gx (x - x0) + gy (y - y0), (x0, y0) its first corner.
struct ScanPlane {
  double z0 = 0, gx = 0, gy = 0;
  ScanInt x0 = 0, y0 = 0;
};

/// The row of a triangle whose largest |plane - height| is the largest (the lowest such row).
struct WorstRow {
  double error = 0;       ///< Its largest error, in T's precision; 0 if none.
  std::size_t start = 0;  ///< Its first pixel (row-major, rows counted down).
  int count = 0;          ///< Its pixels.
  double z = 0;           ///< The plane at its first pixel (in double).
  bool complete = true;   ///< False if the search stopped at a row whose error exceeds the limit.
};

/// The first pass of a triangle's scan: the rows' largest errors on `values` (width x height,
/// row-major, rows counted down; the heights in T's precision), in W lanes (1, or such that the
/// image holds 2 W pixels), stopping at the first row whose error exceeds `limit`. The worst row
/// so far of `prefetch` (the heights in double, or null) is fetched into the cache. Stored as S
/// (see span_max_error).
template <typename T, int W, typename S = T>
[[gnu::always_inline]] inline WorstRow worst_row(const S* values, int width, int height,
                                                 const TriangleRows& rows, const ScanPlane& plane,
                                                 double limit, const double* prefetch) {
  WorstRow worst;
  const T g = static_cast<T>(plane.gx);
  rows.for_each([&](ScanInt y, ScanInt lo, ScanInt hi) __attribute__((always_inline)) {
    const std::size_t start = static_cast<std::size_t>(height - 1 - y) * width + lo;
    const int n = static_cast<int>(hi - lo) + 1;
    const double z = plane.z0 + plane.gx * static_cast<double>(lo - plane.x0) +
                     plane.gy * static_cast<double>(y - plane.y0);
    const double e = span_max_error<T, W, S>(values, start, n, static_cast<T>(z), g);
    if (e > worst.error) {
      worst = {e, start, n, z, true};
      // The row the second pass will read in double, on its way while the rest are searched.
      if (prefetch) __builtin_prefetch(prefetch + start);
      if (e > limit) {
        worst.complete = false;
        return false;
      }
    }
    return true;
  });
  return worst;
}

/// Which lanes worst_row runs in: one value at a time, 16 bytes (4 floats or 2 doubles: SSE2,
/// NEON) or 32 (8 or 4: AVX2, x86-64 only).
enum class ScanLanes { One, Narrow, Wide };

/// The widest lanes this processor has, for an image of `pixels` (One below 16).
ScanLanes widest_scan_lanes(std::size_t pixels);

/// worst_row in the given lanes (which the processor must have).
WorstRow worst_row_in(ScanLanes lanes, const float* values, int width, int height,
                      const TriangleRows& rows, const ScanPlane& plane, double limit,
                      const double* prefetch = nullptr);
WorstRow worst_row_in(ScanLanes lanes, const double* values, int width, int height,
                      const TriangleRows& rows, const ScanPlane& plane, double limit,
                      const double* prefetch = nullptr);
/// worst_row in double on heights stored as floats (exactly: each float is the height): the
/// result is that of the double array holding the same values.
WorstRow worst_row_in_double(ScanLanes lanes, const float* values, int width, int height,
                             const TriangleRows& rows, const ScanPlane& plane, double limit);

}  // namespace basrelief::detail
