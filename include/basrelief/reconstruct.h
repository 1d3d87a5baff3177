#pragma once
/// \file reconstruct.h
/// Local shaping and global blending (paper Sec. 4, METHOD.md stages 5-6): heights for a planar
/// mesh whose facets follow their target normals, pulled toward delta with strength beta, with
/// background vertices held at 0. The whole method is one sparse linear least-squares solve.

#include <functional>
#include <memory>
#include <string>

#include "basrelief/sampling.h"
#include "basrelief/types.h"

namespace basrelief {

/// The facet energy.
enum class Energy {
  /// Eq. 5: |R z_f - R p_f|^2 per facet (mean-subtracted projection). Anisotropic on the grid.
  Paper,
  /// (4/3) A_f |grad z_f - g_f|^2 per facet (P1 gradient): isotropic, consistent on any mesh.
  Gradient,
};

/// How the normal equations are solved.
enum class SolverKind {
  /// Multigrid on large pixel grids and on adaptive meshes of more than 300k unknowns (there
  /// iterated to a relative residual of 1e-12, which gives the Direct heights within about 1e-11
  /// of their range), else Direct.
  Auto,
  /// Conjugate gradients preconditioned by a multigrid V-cycle: geometric on pixel grids,
  /// algebraic (smoothed aggregation) on other meshes.
  Multigrid,
  Dct,     ///< Conjugate gradients preconditioned by a DCT Poisson solve (grids).
  Direct,  ///< Sparse LDL^T factorisation (AMD ordering; two threads where it splits), any mesh.
};

/// Where a facet's target slope comes from.
enum class FacetTarget {
  /// The mean of the slopes of the full-resolution grid's facets whose centroids it covers (each
  /// grid facet's slope from its three pixels, clamped, as on the grid itself). On the grid this
  /// is Vertices exactly; on a coarser mesh it is what the full-resolution energy asks of a facet
  /// that must stay planar (the sum of |G - g_i|^2 over the grid facets is least at their mean).
  /// Measured: adaptive reliefs 30-45% closer (RMS) to the full-resolution one (METHOD.md).
  Pixels,
  /// The paper's letter: the normalised average of the facet's three vertex normals.
  Vertices,
};

/// The parameters of the relief (Eq. 5) and of its solve.
struct ReliefParams {
  double beta = 0.1;    ///< Style: weight pulling heights toward delta, per square pixel.
  double delta = 15.0;  ///< Height the relief is pulled toward, in pixels.
  /// Gradient by default: measured, it keeps adaptive reliefs within 0.5% of the full-resolution
  /// one where Eq. 5 lands 2% away (its grid anisotropy is not reproducible on other meshes).
  Energy energy = Energy::Gradient;
  /// Largest target slope |g| = |(n_x, n_y)| / n_z; steeper (silhouette) normals are clamped.
  double max_slope = 5.0;
  /// Needs the normal image (facet_target_slopes with an image); without one, Vertices.
  FacetTarget facet_target = FacetTarget::Pixels;
  SolverKind solver = SolverKind::Auto;
  double tolerance = 1e-7;    ///< CG: relative residual to reach.
  int max_iterations = 2000;  ///< CG: give up (SolverError) after this many iterations.
};

/// Target slope g_f = (-n_x, -n_y) / n_z of every facet, from the normalised average of its three
/// vertex normals, clamped to |g| <= max_slope. #F by 2.
Points2 facet_target_slopes(const PlanarMesh& mesh, double max_slope);

/// Target slope of every facet as FacetTarget::Pixels defines it: the mean over the grid facets
/// of `image` (rising diagonal, as full_grid_mesh splits by default) whose centroids lie in the
/// facet, each grid facet's slope taken as facet_target_slopes takes it on the grid. A facet
/// covering no grid-facet centroid (a sliver) keeps the average of its vertex normals. The mesh
/// must lie in the image's METHOD.md coordinates. #F by 2.
/// \throw InvalidInputError if max_slope <= 0 or the image's normals do not match its size.
Points2 facet_target_slopes(const PlanarMesh& mesh, const NormalImage& image, double max_slope);

/// After the normals of `image` (and the vertex normals of `mesh` sampled from them) changed only
/// in columns [col0, col1) and rows [row0, row1): recomputes the targets of the facets that read
/// those pixels, giving what facet_target_slopes(mesh, image, max_slope) gives, at the cost of
/// the changed region (a live editor's stroke). `slopes` holds the targets before the change.
/// \throw InvalidInputError as facet_target_slopes, or if slopes has not one row per facet.
void update_facet_target_slopes(Points2& slopes, const PlanarMesh& mesh, const NormalImage& image,
                                double max_slope, int col0, int row0, int col1, int row1);

/// Timings and figures of one solve.
struct SolveReport {
  std::string solver;        ///< "cg-multigrid", "cg-dct", "cg-jacobi", "ldlt".
  std::size_t unknowns = 0;  ///< Free (non-background) vertices.
  std::size_t nonzeros = 0;  ///< In the (upper and lower) normal matrix.
  int iterations = 0;        ///< CG iterations (0 for a direct solve).
  double relative_residual = 0;
  double assemble_seconds = 0;
  double factor_seconds = 0;  ///< Factorisation or preconditioner set-up.
  double solve_seconds = 0;
};

/// The global blending system of a mesh, assembled and factorised (or preconditioned) once.
/// The matrix depends on the mesh, the energy and beta only, so heights for other normals or
/// another delta come from solve() without refactoring.
class BlendingSolver {
 public:
  /// Assembles and factorises. Uses params.beta, energy, solver, tolerance, max_iterations.
  /// \throw InvalidInputError for a mesh without triangles or with negative beta.
  BlendingSolver(const PlanarMesh& mesh, const ReliefParams& params);
  /// Selects the constructor below.
  struct WithoutMeshCopy {};
  /// As above, but keeps no copy of the mesh's vertices and triangles (a tenth of a large
  /// adaptive solve's memory): each solve is then given the mesh, solve(mesh, ...).
  BlendingSolver(const PlanarMesh& mesh, const ReliefParams& params, WithoutMeshCopy);
  ~BlendingSolver();
  BlendingSolver(BlendingSolver&&) noexcept;
  BlendingSolver& operator=(BlendingSolver&&) noexcept;

  /// Heights of all #V vertices (fixed ones exactly 0) for facet slopes (#F by 2) and delta.
  /// When nothing is fixed and beta = 0 the gauge is free: the lowest point is put at 0.
  /// `progress` (may be empty) hears ("solve", fraction) as CG's residual falls; the caller
  /// brackets the stage with 0 and 1.
  /// Not const: it records the solve's figures in report(), so one solver serves one thread at a
  /// time; the factorisation itself is never changed by a solve.
  /// \throw SolverError if CG does not converge or the result is not finite.
  Eigen::VectorXd solve(const Points2& facet_slopes, double delta,
                        const ProgressCallback& progress = {});
  /// The same with the mesh the solver was built from (the only way to solve when it was built
  /// WithoutMeshCopy). The slopes are moved in and freed once the right-hand side is assembled,
  /// before CG's vectors are allocated.
  /// \throw InvalidInputError if the mesh's vertex or facet count is not the solver's; as above.
  Eigen::VectorXd solve(const PlanarMesh& mesh, Points2&& facet_slopes, double delta,
                        const ProgressCallback& progress = {});

  /// Figures of construction and of the last solve.
  [[nodiscard]] const SolveReport& report() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// One-shot: target slopes, assembly, solve. Returns #V heights.
Eigen::VectorXd reconstruct_heights(const PlanarMesh& mesh, const ReliefParams& params,
                                    SolveReport* report = nullptr);

/// The full-resolution heights without building the grid mesh: equal, bit for bit, to
/// reconstruct_heights(full_grid_mesh(image, grid), params) put at the vertices' pixels, in a
/// third of the memory (no vertex, triangle or slope arrays: each row of the system is gathered
/// from the facets around its pixel) and in linear time, rows in parallel. Multigrid CG (what
/// SolverKind::Auto picks on large grids); other solvers and small systems go through the mesh.
/// Returns width * height heights by pixel index (row-major from the top row), 0 on background.
/// `progress` hears ("solve", fraction) as in BlendingSolver::solve. `normals_read`, when given,
/// is called once image.normals has been read for the last time, before the multigrid's set-up
/// (the solve's peak): a caller that owns the normals can free them there (image.foreground is
/// read to the end).
/// \throw InvalidInputError for an image smaller than 2 x 2, without foreground, with normals of
/// the wrong size, or for max_slope <= 0 or beta < 0; SolverError as BlendingSolver::solve.
Eigen::VectorXd reconstruct_grid_heights(const NormalImage& image, const ReliefParams& params,
                                         const GridMeshOptions& grid = {},
                                         SolveReport* report = nullptr,
                                         const ProgressCallback& progress = {},
                                         const std::function<void()>& normals_read = {});

/// The relief mesh: the planar mesh's vertices lifted to `heights`, same triangles.
ReliefMesh lift(const PlanarMesh& mesh, const Eigen::VectorXd& heights);
/// The same, taking the mesh's triangles instead of copying them (and freeing the rest of it).
ReliefMesh lift(PlanarMesh&& mesh, const Eigen::VectorXd& heights);

/// The energy of Eq. 5 (or the gradient energy) of given heights, for tests and diagnostics.
double blending_energy(const PlanarMesh& mesh, const ReliefParams& params,
                       const Eigen::VectorXd& heights);

}  // namespace basrelief
