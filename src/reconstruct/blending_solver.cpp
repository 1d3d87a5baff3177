#include <omp.h>

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>

#include "basrelief/reconstruct.h"
#include "reconstruct/aggregation_amg.h"
#include "reconstruct/assembly.h"
#include "reconstruct/conjugate_gradients.h"
#include "reconstruct/dct_preconditioner.h"
#include "reconstruct/multigrid.h"
#include "reconstruct/sparse_ldlt.h"

namespace basrelief {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// Below detail::kDirectBelow unknowns a direct factorisation is as fast as CG and needs no
// tolerance (the grid route, grid_solve.cpp, uses the same constant).
using detail::kDirectBelow;
// Adaptive (non-lattice) meshes: Auto factorises below this many unknowns and runs CG with
// algebraic multigrid above, where the factorisation's O(n^1.5) cost and its fill take over
// (issue 14's measurements; see aggregation_amg.h).
constexpr int kAlgebraicAbove = 300000;
// Auto's CG on an adaptive mesh stands in for the factorisation, so it iterates until it gives
// the same heights: measured on the armadillo at 1024 px, the heights' error is about ten times
// the relative residual (1e-12 -> 3e-12 of the height range).
constexpr double kAlgebraicTolerance = 1e-12;
// Direct solves of this many unknowns and more use detail::SparseLdlt (SuiteSparse's AMD, two
// threads; sparse_ldlt.h says why); smaller ones Eigen's SimplicialLDLT as before: as fast there,
// and it spares a small relief the loading of AMD's library (3M instructions of a 64 x 64
// relief's 41M), whose output stays as it was.
constexpr int kOwnLdltAbove = 20000;
// Direct solves of this many unknowns and more use detail::SparseLdlt (SuiteSparse's AMD, two
// threads; sparse_ldlt.h says why); smaller ones, Eigen's SimplicialLDLT as before: as fast
// there, and it spares a small relief the loading of AMD's library (3M instructions of a 64 x 64
// relief's 41M), whose output stays as it was.

}  // namespace

struct BlendingSolver::Impl {
  ReliefParams params;
  detail::NormalMatrix matrix;
  PlanarMesh mesh_copy;  // planar geometry for right-hand sides, unless WithoutMeshCopy
  bool has_mesh_copy = false;
  Eigen::Index vertices = 0, facets = 0;  // the mesh's
  bool gauge_free = false;  // nothing fixed and beta = 0: heights known up to a constant
  std::unique_ptr<detail::DctPreconditioner> dct;
  std::unique_ptr<detail::MultigridPreconditioner> multigrid;
  std::unique_ptr<detail::AggregationAmg> amg;
  double tolerance = 0;                      // CG's relative residual to reach
  Eigen::VectorXd last_solution;             // AMG: the last solve's, the next one's start
  Eigen::VectorXd inverse_diagonal;          // Jacobi, when not on a lattice
  std::unique_ptr<detail::SparseLdlt> ldlt;  // kOwnLdltAbove unknowns and more
  std::unique_ptr<Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>>> small_ldlt;
  SolveReport report;

  void apply_preconditioner(const Eigen::VectorXd& r, Eigen::VectorXd& z) const {
    if (multigrid)
      multigrid->apply(r, z);
    else if (amg)
      amg->apply(r, z);
    else if (dct)
      dct->apply(r, z);
    else
      z = inverse_diagonal.cwiseProduct(r);
    if (gauge_free) z.array() -= z.mean();
  }

  // `start` (may be null): the initial guess. b becomes CG's residual.
  Eigen::VectorXd conjugate_gradients(Eigen::VectorXd b, const Eigen::VectorXd* start,
                                      const ProgressCallback& progress) {
    const detail::CsrRows a{matrix.size, matrix.size, matrix.row_start.data(),
                            matrix.columns.data(), matrix.values.data()};
    return detail::conjugate_gradients(
        a, [this](const Eigen::VectorXd& r, Eigen::VectorXd& z) { apply_preconditioner(r, z); },
        std::move(b), tolerance, params.max_iterations, progress, report, start);
  }

  // Heights of all vertices from the right-hand side b (free vertices), the solve's figures into
  // the report; `t`: when the solve started.
  Eigen::VectorXd solve_system(Eigen::VectorXd b, Clock::time_point t,
                               const ProgressCallback& progress) {
    Impl& m = *this;
    if (m.gauge_free)
      b.array() -= b.mean();  // exact rhs is orthogonal to constants; drop round-off
    Eigen::VectorXd x;
    if (m.ldlt || m.small_ldlt) {
      x = m.ldlt ? m.ldlt->solve(b) : Eigen::VectorXd(m.small_ldlt->solve(b));
      m.report.iterations = 0;
      m.report.relative_residual = 0;
    } else {
      // With algebraic multigrid (large adaptive meshes, where the factorisation's re-solve cost
      // only a right-hand side) a re-solve starts from the last heights: after an edit of the
      // normals or delta they are close, and fewer iterations reach the same residual.
      const bool warm = m.amg && m.last_solution.size() == b.size();
      x = m.conjugate_gradients(std::move(b), warm ? &m.last_solution : nullptr, progress);
      if (m.amg) m.last_solution = x;
    }
    if (!x.allFinite()) throw SolverError("the solve produced non-finite heights");
    if (m.gauge_free) x.array() -= x.minCoeff();
    Eigen::VectorXd heights = Eigen::VectorXd::Zero(m.vertices);
    for (int i = 0; i < m.matrix.size; ++i) heights[m.matrix.free_to_vertex[i]] = x[i];
    m.report.solve_seconds = seconds_since(t);
    return heights;
  }
};

BlendingSolver::BlendingSolver(const PlanarMesh& mesh, const ReliefParams& params)
    : BlendingSolver(mesh, params, WithoutMeshCopy{}) {
  Impl& m = *impl_;
  m.mesh_copy.vertices = mesh.vertices;
  m.mesh_copy.triangles = mesh.triangles;
  m.has_mesh_copy = true;
}

BlendingSolver::BlendingSolver(const PlanarMesh& mesh, const ReliefParams& params, WithoutMeshCopy)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  if (mesh.triangles.rows() == 0) throw InvalidInputError("the mesh has no triangles");
  if (!(params.beta >= 0)) throw InvalidInputError("beta must be >= 0");
  if (static_cast<Eigen::Index>(mesh.fixed.size()) != mesh.vertices.rows())
    throw InvalidInputError("the mesh's fixed flags do not match its vertices");
  m.params = params;
  m.vertices = mesh.vertices.rows();
  m.facets = mesh.triangles.rows();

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
  m.tolerance = params.tolerance;
  if (kind == SolverKind::Auto) {
    if (layout) {
      kind = m.matrix.size >= kDirectBelow ? SolverKind::Multigrid : SolverKind::Direct;
    } else if (m.matrix.size >= kAlgebraicAbove) {
      kind = SolverKind::Multigrid;
      m.tolerance = std::min(params.tolerance, kAlgebraicTolerance);
    } else {
      kind = SolverKind::Direct;
    }
  }
  if (kind == SolverKind::Multigrid && !layout) {
    const detail::CsrView a{m.matrix.size, m.matrix.size, m.matrix.row_start.data(),
                            m.matrix.columns.data(), m.matrix.values.data()};
    m.amg = std::make_unique<detail::AggregationAmg>(a);
    m.report.solver = "cg-amg";
  } else if ((kind == SolverKind::Multigrid || kind == SolverKind::Dct) && !layout) {
    kind = SolverKind::Dct;  // falls back to Jacobi below: neither needs more than a mesh
  }
  if (m.amg) {
    // set up above
  } else if (kind == SolverKind::Multigrid) {
    std::vector<int> site(static_cast<std::size_t>(m.matrix.size));
    for (int i = 0; i < m.matrix.size; ++i) site[i] = layout->site[m.matrix.free_to_vertex[i]];
    // The finest level is a view of m.matrix, which outlives the preconditioner (member order).
    const detail::CsrRows view{m.matrix.size, m.matrix.size, m.matrix.row_start.data(),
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
    // Singular when gauge-free (constants are a null vector). Adding e0 e0^T makes it definite,
    // and for a right-hand side orthogonal to the constants the solution still solves the
    // original system, with z_0 = 0. The diagonal is positive whenever vertex 0 has a facet.
    double shift = 0;
    if (m.gauge_free) {
      double d = 0;
      for (int k = m.matrix.row_start[0]; k < m.matrix.row_start[1]; ++k)
        if (m.matrix.columns[k] == 0) d = m.matrix.values[k];
      shift = d > 0 ? d : 1.0;
    }
    if (m.matrix.size >= kOwnLdltAbove) {
      const detail::CsrView a{m.matrix.size, m.matrix.size, m.matrix.row_start.data(),
                              m.matrix.columns.data(), m.matrix.values.data()};
      // Two threads when OpenMP allows two (the result is the same with one).
      m.ldlt = std::make_unique<detail::SparseLdlt>(a, shift, omp_get_max_threads() > 1);
    } else {
      // Symmetric with full storage: the compressed rows are also valid compressed columns.
      Eigen::Map<const Eigen::SparseMatrix<double>> a(
          m.matrix.size, m.matrix.size, static_cast<Eigen::Index>(m.matrix.nonzeros()),
          m.matrix.row_start.data(), m.matrix.columns.data(), m.matrix.values.data());
      Eigen::SparseMatrix<double> copy = a;
      copy.coeffRef(0, 0) += shift;
      m.small_ldlt = std::make_unique<Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>>>();
      m.small_ldlt->compute(copy);
      if (m.small_ldlt->info() != Eigen::Success)
        throw SolverError("the sparse factorisation failed (matrix not positive definite)");
    }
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
  Impl& m = *impl_;
  if (!m.has_mesh_copy)
    throw InvalidInputError("the solver keeps no copy of its mesh: it needs the mesh to solve");
  if (facet_slopes.rows() != m.facets)
    throw InvalidInputError("facet slopes do not match the mesh's facets");
  const auto t = Clock::now();
  if (m.matrix.size == 0) return Eigen::VectorXd::Zero(m.vertices);
  Eigen::VectorXd b = detail::assemble_rhs(m.matrix, m.mesh_copy, m.params.energy, facet_slopes,
                                           m.params.beta, delta);
  return m.solve_system(std::move(b), t, progress);
}

Eigen::VectorXd BlendingSolver::solve(const PlanarMesh& mesh, Points2&& facet_slopes, double delta,
                                      const ProgressCallback& progress) {
  Impl& m = *impl_;
  if (mesh.vertices.rows() != m.vertices || mesh.triangles.rows() != m.facets)
    throw InvalidInputError("the mesh is not the one the solver was built from");
  if (facet_slopes.rows() != m.facets)
    throw InvalidInputError("facet slopes do not match the mesh's facets");
  const auto t = Clock::now();
  if (m.matrix.size == 0) return Eigen::VectorXd::Zero(m.vertices);
  Eigen::VectorXd b =
      detail::assemble_rhs(m.matrix, mesh, m.params.energy, facet_slopes, m.params.beta, delta);
  Points2().swap(facet_slopes);
  return m.solve_system(std::move(b), t, progress);
}

}  // namespace basrelief
