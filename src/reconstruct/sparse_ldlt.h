#pragma once
// A sparse LDL^T factorisation for the blending systems of adaptive meshes: SuiteSparse's AMD
// ordering, then an up-looking LDL^T (row by row, each row a sparse triangular solve along the
// elimination tree). The elimination tree is split into two sets of disjoint subtrees of about
// equal work and the rows above them; the subtrees' rows are factorised on two threads, and so
// are the rows above, each in three parts: its columns in either set by that set's thread, then
// its columns above on one thread (the column counts are split the same way).
//
// Why not Eigen's SimplicialLDLT, which it replaces (the armadillo at 1024 px, k = 5/9: 120k
// unknowns, 1.8e8 flops, 2.5M nonzeros in L): Eigen's own minimum-degree ordering took 0.10 s of
// its 0.18 s, SuiteSparse's AMD gives the same fill in 0.048 s; and the subtrees' rows are
// independent, so a second core takes 41% of the numeric work. CHOLMOD's supernodal
// factorisation (AMD, Debian's OpenBLAS) was slower than either on these matrices (0.23-0.25 s:
// the supernodes of a planar mesh's factor are small, and its time went to page faults and
// bookkeeping, not to the BLAS).
//
// The result does not depend on the thread count: the split depends on the matrix alone, every
// part is computed by the same operations in the same order whichever thread runs it (one thread
// runs them in turn), and each column of L receives its entries in increasing row order.

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "reconstruct/aggregation_amg.h"  // CsrView

namespace basrelief::detail {

class SparseLdlt {
 public:
  /// Factorises the symmetric matrix `a` (full storage: both triangles, columns sorted in each
  /// row), with `first_diagonal_shift` added to a(0, 0). `two_threads`: whether the two sets
  /// of subtrees may be factorised at once (the result is the same either way).
  /// \throw SolverError if a pivot is zero or not finite (as Eigen's SimplicialLDLT, which this
  /// replaced, only those stop it).
  SparseLdlt(const CsrView& a, double first_diagonal_shift, bool two_threads);

  /// x = A^-1 b (b: rows of a).
  [[nodiscard]] Eigen::VectorXd solve(const Eigen::VectorXd& b) const;

  /// Nonzeros of L below the diagonal.
  [[nodiscard]] std::size_t factor_nonzeros() const { return factor_nonzeros_; }
  /// The smaller set's share of the work's estimate when two threads ran, else 0.
  [[nodiscard]] double parallel_share() const { return parallel_share_; }

 private:
  int n_ = 0;
  std::vector<int> perm_;          // perm_[k]: the row of a at position k of the factor
  std::vector<int> column_start_;  // L by columns: n + 1
  // Left uninitialised until the numeric phase writes them (value-initialised vectors cost a
  // serial pass of zeros and its page faults, 0.014 s at 1024 px; written by the two threads,
  // the pages are touched in parallel).
  std::unique_ptr<int[]> row_index_;
  std::unique_ptr<double[]> value_;
  std::size_t factor_nonzeros_ = 0;
  std::vector<double> diagonal_;  // D
  double parallel_share_ = 0;
};

}  // namespace basrelief::detail
