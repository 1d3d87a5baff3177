#pragma once
// A fast Poisson solve as preconditioner for conjugate gradients on pixel-grid meshes.
// The grid's blending matrix is, away from the object's outline, a constant stencil; the same
// stencil with reflecting (Neumann) ends on the whole bounding lattice is diagonalised by the
// 2D DCT, so its inverse costs two transforms (FFTW's REDFT10/REDFT01). Restricted to the free
// vertices it is a good approximate inverse for every beta, which is why CG then needs about
// ten iterations where a Jacobi preconditioner needs thousands at small beta.

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <vector>

#include "basrelief/types.h"

namespace basrelief::detail {

/// Where each vertex sits on an integer lattice of pixel centres.
struct LatticeLayout {
  int width = 0, height = 0;  // lattice size
  std::vector<int> site;      // per vertex: row * width + col on the lattice
};

/// The layout when every vertex lies at a pixel centre (x - 0.5, y - 0.5 integers), else none.
std::optional<LatticeLayout> lattice_layout(const Points2& vertices);

class DctPreconditioner {
 public:
  /// Preconditions the free vertices `free_to_vertex` of a lattice mesh with the stencil
  /// axis_weight * (5-point Laplacian) + diagonal_weight * (isotropic diagonal Laplacian) + shift.
  DctPreconditioner(const LatticeLayout& layout, const std::vector<int>& free_to_vertex,
                    double axis_weight, double diagonal_weight, double shift);
  ~DctPreconditioner();
  DctPreconditioner(const DctPreconditioner&) = delete;
  DctPreconditioner& operator=(const DctPreconditioner&) = delete;

  /// z = M^-1 r (r, z over free vertices). Not thread-safe: uses an internal work array.
  void apply(const Eigen::VectorXd& r, Eigen::VectorXd& z) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace basrelief::detail
