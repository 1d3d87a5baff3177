#pragma once
// Smoothed-aggregation algebraic multigrid (Vanek, Mandel, Brezina 1996) for the blending system
// on adaptive (unstructured) meshes, used as the preconditioner of conjugate gradients.
//
// Why: the sparse LDL^T of an adaptive mesh costs O(n^1.5) flops (measured at 1.2 M unknowns:
// 8e9 flops with AMD, 5e9 with METIS, 4.8 s on one core) and holds its factor (450 MB there);
// Debian ships no MPI-free AMG library (see multigrid.h) and only the reference BLAS, which
// makes CHOLMOD's supernodal factorisation no faster (4.1 s factor + 6.7 s METIS analysis).
// The geometric multigrid of multigrid.h needs a lattice; aggregation needs only the matrix.
//
// Levels: strong connections |a_ij| > theta sqrt(a_ii a_jj); greedy aggregates (a root and its
// free strong neighbours, then the rest joined to a neighbouring aggregate), in index order so
// the hierarchy is deterministic; the tentative piecewise-constant interpolation smoothed by one
// damped Jacobi step; A_coarse = P^T A P. One symmetric V(1,1) cycle with forward then backward
// Gauss-Seidel, so the preconditioner is symmetric positive definite; the coarsest level is
// factorised.

#include <Eigen/Core>
#include <memory>
#include <vector>

namespace basrelief::detail {

/// A sparse matrix in compressed rows, columns sorted in each row, that someone else owns.
struct CsrView {
  int rows = 0, cols = 0;
  const int* start = nullptr;  // rows + 1
  const int* column = nullptr;
  const double* value = nullptr;
  [[nodiscard]] std::size_t nonzeros() const { return static_cast<std::size_t>(start[rows]); }
};

/// A sparse matrix in compressed rows, columns sorted in each row.
struct CsrMatrix {
  int rows = 0, cols = 0;
  std::vector<int> start{0};  // rows + 1
  std::vector<int> column;
  std::vector<double> value;
  [[nodiscard]] std::size_t nonzeros() const { return column.size(); }
  [[nodiscard]] CsrView view() const {
    return {rows, cols, start.data(), column.data(), value.data()};
  }
};

class AggregationAmg {
 public:
  /// `a` symmetric positive (semi-)definite with full storage; it is not copied and must
  /// outlive the preconditioner.
  explicit AggregationAmg(CsrView a);
  ~AggregationAmg();
  AggregationAmg(const AggregationAmg&) = delete;
  AggregationAmg& operator=(const AggregationAmg&) = delete;

  /// z = M^-1 r, one V-cycle from z = 0.
  void apply(const Eigen::VectorXd& r, Eigen::VectorXd& z) const;

  [[nodiscard]] int levels() const;
  /// Sum of the levels' nonzeros over the finest level's.
  [[nodiscard]] double operator_complexity() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace basrelief::detail
