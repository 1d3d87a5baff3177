#pragma once
// Geometric multigrid for the blending system on pixel-grid meshes, used as the preconditioner of
// conjugate gradients. Why by hand: Debian ships no algebraic multigrid that is header-only or
// free of MPI (no AMGCL; hypre and PETSc need MPI), and a DCT Poisson preconditioner on the
// bounding rectangle ignores the background held at 0: measured at 1024 x 1024 it needs 70-150
// iterations at beta = 0 on masked images. Multigrid with Galerkin coarse operators sees the
// mask at every level, so its iteration count stays near ten for every beta.
//
// Levels: the lattice of free vertices, coarsened by two in each direction with bilinear
// interpolation P (weights to coarse nodes on the even sites); A_coarse = P^T A P; the coarsest
// level (a few thousand unknowns) is factorised. One symmetric V(1,1) cycle with forward then
// backward Gauss-Seidel, so the preconditioner is symmetric positive definite.
//
// Matrices are plain compressed rows: the finest level is the caller's matrix itself (a view, no
// copy: at full resolution it is the largest array of the solve), coarse levels and P are owned.

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

namespace basrelief::detail {

/// Compressed rows, columns sorted within each row; borrowed arrays. Entry k's value is
/// values[k], or table[codes[k]] when codes is set: the pixel grid's finest matrix has at most 63
/// distinct values (the seven entries of nine border classes), so one byte names each, an eighth
/// of the bytes of the solve's largest array (257 MB less at 4096 px) and of the smoother's reads.
struct CsrRows {
  int rows = 0, cols = 0;
  const int* start = nullptr;           // rows + 1
  const int* columns = nullptr;         // start[rows]
  const double* values = nullptr;       // start[rows], or null with codes
  const std::uint8_t* codes = nullptr;  // start[rows]
  const double* table = nullptr;        // the values codes name
  [[nodiscard]] double value(std::ptrdiff_t k) const { return codes ? table[codes[k]] : values[k]; }
};

/// The two ways of storing values, as arrays (v[k]): the hot loops are compiled for each
/// (with_values) instead of testing codes at every entry.
struct PlainValues {
  const double* values;
  double operator[](std::ptrdiff_t k) const { return values[k]; }
};
struct CodedValues {
  const std::uint8_t* codes;
  const double* table;
  double operator[](std::ptrdiff_t k) const { return table[codes[k]]; }
};
template <class F>
decltype(auto) with_values(const CsrRows& a, F&& f) {
  if (a.codes) return f(CodedValues{a.codes, a.table});
  return f(PlainValues{a.values});
}

/// Compressed rows, owned. Value float for the interpolation, whose weights (1, 1/2, 1/4) are
/// exact in single precision: half the bytes, the same products.
template <class Value>
struct Csr {
  int rows = 0, cols = 0;
  std::vector<int> start{0};
  std::vector<int> columns;
  std::vector<Value> values;
};
using CsrOwned = Csr<double>;
using Interpolation = Csr<float>;

inline CsrRows view(const CsrOwned& a) {
  return {a.rows, a.cols, a.start.data(), a.columns.data(), a.values.data()};
}

/// s / d for 0 <= s < 2^31 and d >= 1 by a multiplication: an integer division takes tens of
/// cycles, and the lattice's loops divide every site (the finest interpolation's three passes
/// took 10 ms at 1024 px).
class Divider {
 public:
  explicit Divider(int d) : d_(d), inverse_(1.0 / d) {}
  int operator()(int s) const {
    int q = static_cast<int>(static_cast<double>(s) * inverse_);  // off by at most one
    if (q * static_cast<long long>(d_) > s)
      --q;
    else if ((static_cast<long long>(q) + 1) * d_ <= s)  // q + 1 in 64 bits: q may be INT_MAX
      ++q;
    return q;
  }

 private:
  int d_;
  double inverse_;
};

/// Loops shorter than this run on one thread: a parallel region costs microseconds, and more on a
/// busy machine where each one waits for its slowest thread (the coarse levels are small).
inline constexpr int kParallelMin = 1 << 15;

/// y = A x, in parallel over rows; each row summed in column order from 0, so the result does
/// not depend on the number of threads (and equals Eigen's row-major sparse product).
void multiply(const CsrRows& a, const double* x, double* y);

class MultigridPreconditioner {
 public:
  /// `a` (square, over the free vertices) must outlive the preconditioner; `site` gives each free
  /// vertex's position on a lattice of width x height sites (row-major).
  MultigridPreconditioner(const CsrRows& a, const std::vector<int>& site, int width, int height);
  ~MultigridPreconditioner();
  MultigridPreconditioner(const MultigridPreconditioner&) = delete;
  MultigridPreconditioner& operator=(const MultigridPreconditioner&) = delete;

  /// z = M^-1 r, one V-cycle from z = 0.
  void apply(const Eigen::VectorXd& r, Eigen::VectorXd& z) const;

  [[nodiscard]] int levels() const;
  /// Level l's matrix (level 0: the caller's), for tests.
  [[nodiscard]] CsrRows matrix(int level) const;
  /// The interpolation from level l + 1 to level l (fine x coarse), for tests.
  [[nodiscard]] const Interpolation& prolongation(int level) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace basrelief::detail
