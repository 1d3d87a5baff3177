#include "reconstruct/conjugate_gradients.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace basrelief::detail {

Eigen::VectorXd conjugate_gradients(const CsrRows& a, const Preconditioner& precondition,
                                    Eigen::VectorXd b, double tolerance, int max_iterations,
                                    const ProgressCallback& progress, SolveReport& report,
                                    const Eigen::VectorXd* start) {
  const double b_norm = b.norm();
  Eigen::VectorXd x = Eigen::VectorXd::Zero(b.size());
  report.iterations = 0;
  report.relative_residual = 0;
  if (b_norm == 0) return x;
  // z and q share one vector: A p is dead once the residual is updated, before the next
  // preconditioning writes z, and z is dead once p is updated, before the next product. One
  // vector of the unknowns' size less (42 MB at 4096 px), the same operations.
  Eigen::VectorXd r = std::move(b), p, zq(r.size());
  Eigen::VectorXd &z = zq, &q = zq;
  if (start) {
    x = *start;
    multiply(a, x.data(), q.data());
    r -= q;
    report.relative_residual = r.norm() / b_norm;
    if (report.relative_residual < tolerance) return x;
  }
  precondition(r, z);
  p = z;
  double rz = r.dot(z);
  for (int it = 1; it <= max_iterations; ++it) {
    multiply(a, p.data(), q.data());
    const double pq = p.dot(q);
    if (!(pq > 0))
      throw SolverError("conjugate gradients broke down (matrix not positive definite)");
    const double alpha = rz / pq;
    // Element by element in parallel (the same bits as Eigen's x += alpha p); the dot products
    // stay Eigen's, whose grouping of the sum does not depend on the threads.
    const Eigen::Index n = x.size();
    double *xs = x.data(), *rs = r.data();
    const double *ps = p.data(), *qs = q.data();
#pragma omp parallel for schedule(static) if (n >= kParallelMin)
    for (Eigen::Index i = 0; i < n; ++i) {
      xs[i] += alpha * ps[i];
      rs[i] -= alpha * qs[i];
    }
    report.iterations = it;
    report.relative_residual = r.norm() / b_norm;
    if (!std::isfinite(report.relative_residual))
      throw SolverError("conjugate gradients produced non-finite values");
    if (report.relative_residual < tolerance) return x;
    // The residual falls about geometrically: its logarithm tells how far along CG is.
    if (progress)
      progress("solve",
               std::clamp(std::log(report.relative_residual) / std::log(tolerance), 0.0, 0.99));
    precondition(r, z);
    const double rz_next = r.dot(z);
    const double beta = rz_next / rz;
    double* pp = p.data();
    const double* zs = z.data();
#pragma omp parallel for schedule(static) if (n >= kParallelMin)
    for (Eigen::Index i = 0; i < n; ++i) pp[i] = zs[i] + beta * pp[i];
    rz = rz_next;
  }
  throw SolverError("conjugate gradients did not converge in " + std::to_string(max_iterations) +
                    " iterations (relative residual " + std::to_string(report.relative_residual) +
                    ")");
}

}  // namespace basrelief::detail
