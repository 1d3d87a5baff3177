#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>

#include "basrelief/reconstruct.h"
#include "reconstruct/assembly.h"
#include "reconstruct/dct_preconditioner.h"
#include "reconstruct/multigrid.h"

namespace basrelief {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// Below this many unknowns a direct factorisation is as fast as CG and needs no tolerance.
constexpr int kDirectBelow = 20000;

}  // namespace

struct BlendingSolver::Impl {
  ReliefParams params;
  detail::NormalMatrix matrix;
  PlanarMesh mesh_copy;     // planar geometry, for right-hand sides of later solves
  bool released = false;    // release_mesh() gave mesh_copy away
  bool gauge_free = false;  // nothing fixed and beta = 0: heights known up to a constant
  std::unique_ptr<detail::DctPreconditioner> dct;
  std::unique_ptr<detail::MultigridPreconditioner> multigrid;
  Eigen::VectorXd inverse_diagonal;  // Jacobi, when not on a lattice
  std::unique_ptr<Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>>> ldlt;
  SolveReport report;

  void apply_preconditioner(const Eigen::VectorXd& r, Eigen::VectorXd& z) const {
    if (multigrid)
      multigrid->apply(r, z);
    else if (dct)
      dct->apply(r, z);
    else
      z = inverse_diagonal.cwiseProduct(r);
    if (gauge_free) z.array() -= z.mean();
  }

  Eigen::VectorXd right_hand_side(const Points2& facet_slopes, double delta) const {
    if (released) throw InvalidInputError("the solver's mesh was released");
    if (facet_slopes.rows() != mesh_copy.triangles.rows())
      throw InvalidInputError("facet slopes do not match the mesh's facets");
    if (matrix.size == 0) return {};
    Eigen::VectorXd b =
        detail::assemble_rhs(matrix, mesh_copy, params.energy, facet_slopes, params.beta, delta);
    if (gauge_free) b.array() -= b.mean();  // exact rhs is orthogonal to constants; drop round-off
    return b;
  }

  // Heights of all vertices from the right-hand side over the free ones; `t` started the solve.
  Eigen::VectorXd solve_system(Eigen::VectorXd b, Clock::time_point t,
                               const ProgressCallback& progress) {
    Eigen::VectorXd heights = Eigen::VectorXd::Zero(mesh_copy.vertices.rows());
    if (matrix.size == 0) return heights;
    Eigen::VectorXd x;
    if (ldlt) {
      x = ldlt->solve(b);
      report.iterations = 0;
      report.relative_residual = 0;
    } else {
      x = conjugate_gradients(b, progress);
    }
    if (!x.allFinite()) throw SolverError("the solve produced non-finite heights");
    if (gauge_free) x.array() -= x.minCoeff();
    for (int i = 0; i < matrix.size; ++i) heights[matrix.free_to_vertex[i]] = x[i];
    report.solve_seconds = seconds_since(t);
    return heights;
  }

  Eigen::VectorXd conjugate_gradients(const Eigen::VectorXd& b, const ProgressCallback& progress) {
    const double b_norm = b.norm();
    Eigen::VectorXd x = Eigen::VectorXd::Zero(b.size());
    report.iterations = 0;
    report.relative_residual = 0;
    if (b_norm == 0) return x;
    Eigen::VectorXd r = b, z, p, q;
    apply_preconditioner(r, z);
    p = z;
    double rz = r.dot(z);
    for (int it = 1; it <= params.max_iterations; ++it) {
      detail::multiply(matrix, p, q);
      const double pq = p.dot(q);
      if (!(pq > 0))
        throw SolverError("conjugate gradients broke down (matrix not positive definite)");
      const double alpha = rz / pq;
      x += alpha * p;
      r -= alpha * q;
      report.iterations = it;
      report.relative_residual = r.norm() / b_norm;
      if (!std::isfinite(report.relative_residual))
        throw SolverError("conjugate gradients produced non-finite values");
      if (report.relative_residual < params.tolerance) return x;
      // The residual falls about geometrically: its logarithm tells how far along CG is.
      if (progress)
        progress(
            "solve",
            std::clamp(std::log(report.relative_residual) / std::log(params.tolerance), 0.0, 0.99));
      apply_preconditioner(r, z);
      const double rz_next = r.dot(z);
      p = z + (rz_next / rz) * p;
      rz = rz_next;
    }
    throw SolverError("conjugate gradients did not converge in " +
                      std::to_string(params.max_iterations) + " iterations (relative residual " +
                      std::to_string(report.relative_residual) + ")");
  }
};

BlendingSolver::BlendingSolver(const PlanarMesh& mesh, const ReliefParams& params)
    : BlendingSolver(PlanarMesh{mesh.vertices, mesh.triangles, {}, mesh.fixed}, params) {}

BlendingSolver::BlendingSolver(PlanarMesh&& input, const ReliefParams& params)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  if (input.triangles.rows() == 0) throw InvalidInputError("the mesh has no triangles");
  if (!(params.beta >= 0)) throw InvalidInputError("beta must be >= 0");
  if (static_cast<Eigen::Index>(input.fixed.size()) != input.vertices.rows())
    throw InvalidInputError("the mesh's fixed flags do not match its vertices");
  m.params = params;
  m.mesh_copy = std::move(input);
  const PlanarMesh& mesh = m.mesh_copy;

  auto t = Clock::now();
  m.matrix = detail::assemble_normal_matrix(mesh, params.energy, params.beta);
  m.report.assemble_seconds = seconds_since(t);
  m.report.unknowns = static_cast<std::size_t>(m.matrix.size);
  m.report.nonzeros = m.matrix.nonzeros();
  m.gauge_free = params.beta == 0 && m.matrix.size == static_cast<int>(mesh.vertices.rows());
  if (m.matrix.size == 0) {
    m.report.solver = "none";
    return;
  }

  t = Clock::now();
  const std::optional<detail::LatticeLayout> layout = detail::lattice_layout(mesh.vertices);
  SolverKind kind = params.solver;
  if (kind == SolverKind::Auto)
    kind = (layout && m.matrix.size >= kDirectBelow) ? SolverKind::Multigrid : SolverKind::Direct;
  if ((kind == SolverKind::Multigrid || kind == SolverKind::Dct) && !layout) {
    kind = SolverKind::Dct;  // falls back to Jacobi below: neither needs more than a mesh
  }
  if (kind == SolverKind::Multigrid) {
    std::vector<int> site(static_cast<std::size_t>(m.matrix.size));
    for (int i = 0; i < m.matrix.size; ++i) site[i] = layout->site[m.matrix.free_to_vertex[i]];
    // The finest level is a view of m.matrix, which outlives the preconditioner (member order).
    const detail::CsrView view{m.matrix.size, m.matrix.size, m.matrix.row_start.data(),
                               m.matrix.columns.data(), m.matrix.values.data()};
    m.multigrid = std::make_unique<detail::MultigridPreconditioner>(view, site, layout->width,
                                                                    layout->height);
    m.report.solver = "cg-multigrid";
  } else if (kind == SolverKind::Dct) {
    if (layout) {
      // The stencil of each energy on the grid (METHOD.md): Eq. 5 gives edge weights 2/3 on the
      // axes and on one diagonal, the gradient energy 4/3 on the axes only.
      const bool paper = params.energy == Energy::Paper;
      m.dct = std::make_unique<detail::DctPreconditioner>(*layout, m.matrix.free_to_vertex,
                                                          paper ? 2.0 / 3.0 : 4.0 / 3.0,
                                                          paper ? 2.0 / 3.0 : 0.0, params.beta);
      m.report.solver = "cg-dct";
    } else {
      m.inverse_diagonal.resize(m.matrix.size);
      for (int i = 0; i < m.matrix.size; ++i) {
        double d = 0;
        for (int k = m.matrix.row_start[i]; k < m.matrix.row_start[i + 1]; ++k)
          if (m.matrix.columns[k] == i) d = m.matrix.values[k];
        m.inverse_diagonal[i] = d > 0 ? 1.0 / d : 1.0;
      }
      m.report.solver = "cg-jacobi";
    }
  } else {
    // Symmetric with full storage: the compressed rows are also valid compressed columns.
    Eigen::Map<const Eigen::SparseMatrix<double>> a(
        m.matrix.size, m.matrix.size, static_cast<Eigen::Index>(m.matrix.nonzeros()),
        m.matrix.row_start.data(), m.matrix.columns.data(), m.matrix.values.data());
    Eigen::SparseMatrix<double> copy = a;
    if (m.gauge_free) {
      // Singular (constants are a null vector). Adding e0 e0^T makes it definite, and for a
      // right-hand side orthogonal to the constants the solution still solves the original
      // system, with z_0 = 0.
      copy.coeffRef(0, 0) += copy.coeff(0, 0) > 0 ? copy.coeff(0, 0) : 1.0;
    }
    m.ldlt = std::make_unique<Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>>>();
    m.ldlt->compute(copy);
    if (m.ldlt->info() != Eigen::Success)
      throw SolverError("the sparse factorisation failed (matrix not positive definite)");
    m.report.solver = "ldlt";
  }
  m.report.factor_seconds = seconds_since(t);
}

BlendingSolver::~BlendingSolver() = default;
BlendingSolver::BlendingSolver(BlendingSolver&&) noexcept = default;
BlendingSolver& BlendingSolver::operator=(BlendingSolver&&) noexcept = default;

const SolveReport& BlendingSolver::report() const { return impl_->report; }

Eigen::VectorXd BlendingSolver::solve(const Points2& facet_slopes, double delta,
                                      const ProgressCallback& progress) {
  const auto t = Clock::now();
  return impl_->solve_system(impl_->right_hand_side(facet_slopes, delta), t, progress);
}

Eigen::VectorXd BlendingSolver::solve(Points2&& facet_slopes, double delta,
                                      const ProgressCallback& progress) {
  const auto t = Clock::now();
  Eigen::VectorXd b = impl_->right_hand_side(facet_slopes, delta);
  facet_slopes = Points2();  // #F by 2 doubles, not needed while CG runs
  return impl_->solve_system(std::move(b), t, progress);
}

PlanarMesh BlendingSolver::release_mesh() {
  impl_->released = true;
  return std::move(impl_->mesh_copy);
}

}  // namespace basrelief
