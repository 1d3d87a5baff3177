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

#include <Eigen/SparseCore>
#include <memory>
#include <vector>

#include "reconstruct/dct_preconditioner.h"

namespace basrelief::detail {

class MultigridPreconditioner {
 public:
  using Matrix = Eigen::SparseMatrix<double, Eigen::RowMajor, int>;

  /// `a` over the free vertices; `site` gives each free vertex's position on a lattice of
  /// width x height sites (row-major).
  MultigridPreconditioner(Matrix a, const std::vector<int>& site, int width, int height);
  ~MultigridPreconditioner();
  MultigridPreconditioner(const MultigridPreconditioner&) = delete;
  MultigridPreconditioner& operator=(const MultigridPreconditioner&) = delete;

  /// z = M^-1 r, one V-cycle from z = 0.
  void apply(const Eigen::VectorXd& r, Eigen::VectorXd& z) const;

  [[nodiscard]] int levels() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace basrelief::detail
