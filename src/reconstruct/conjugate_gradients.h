#pragma once
// Preconditioned conjugate gradients on a compressed-row matrix, shared by BlendingSolver and the
// mesh-free full-resolution solve (grid_solve.cpp), so both do the same operations in the same
// order and give the same bits.

#include <Eigen/Core>
#include <functional>

#include "basrelief/reconstruct.h"
#include "reconstruct/multigrid.h"

namespace basrelief::detail {

/// Below this many unknowns SolverKind::Auto factorises instead (as blending_solver.cpp's
/// kDirectBelow: keep the two equal, or the grid route would pick multigrid where the mesh
/// route picks LDL^T).
inline constexpr int kDirectBelow = 20000;

/// z = M r. z comes in holding other values (it is also CG's A p): a preconditioner must not read
/// them.
using Preconditioner = std::function<void(const Eigen::VectorXd& r, Eigen::VectorXd& z)>;

/// x with |A x - b| < tolerance |b| from x = 0, or from *start when given (no iteration when
/// that already fits); fills report.iterations and relative_residual. b is taken by value: it
/// becomes the residual (move it in to hold one vector less).
/// \throw SolverError on breakdown, non-finite values or no convergence in max_iterations.
Eigen::VectorXd conjugate_gradients(const CsrRows& a, const Preconditioner& precondition,
                                    Eigen::VectorXd b, double tolerance, int max_iterations,
                                    const ProgressCallback& progress, SolveReport& report,
                                    const Eigen::VectorXd* start = nullptr);

}  // namespace basrelief::detail
