#pragma once
/// \file schuller2014.h
/// Schüller, Panozzo, Sorkine-Hornung 2014, "Appearance-Mimicking Surfaces" (ACM TOG 33(6)), as
/// ../shared/paper/baselines.md section 4 digests the authors' createAMS.m: every vertex of a 3D
/// model slides along its view ray, v_i = o + lambda_i d_i, inside per-vertex bounds on lambda,
/// so that seen from the view the surface looks like the model: the energy
///
///     E(lambda) = sum_i w_i^2 / A_i || (L (lambda . d))_i - lambda_i theta_i ||^2,
///
/// with L the cotangent Laplacian of the input, A_i its vertex areas and theta_i = (L v^0)_i /
/// lambda^0_i, asks each vertex's mean-curvature normal to be the input's scaled by
/// lambda_i / lambda^0_i (the scale-invariant Laplacian). In the orthographic limit (the viewpoint
/// at infinity, as the render stage looks at models) theta = 0, d is the view direction and the
/// energy is that of the input's Laplacian of the displacement along the view.
///
/// solve_appearance_mimicking solves the general problem (any bounds, fixed vertices, weights,
/// depth-order rows); schuller2014 builds the bas-relief problem of a model seen from a view
/// (a slab of a given thickness, the nearest vertex fixed, visibility weights, depth order) and
/// solves it. Both only compute; neither prints.

#include <cstddef>
#include <optional>
#include <utility>
#include <vector>

#include "basrelief/render.h"
#include "basrelief/types.h"

namespace basrelief {

/// One depth-order row: vertex `vertex` stays in front of (nearer the viewer than, lambda no
/// larger than) the point with barycentric weights `weights` on the triangle `corners`, or
/// behind it with `behind`. The barycentric combination of lambda stands for the ray's hit
/// (exact in the orthographic case, an approximation in perspective, as in the paper).
struct AmsOrderConstraint {
  int vertex = 0;
  Eigen::Vector3i corners = Eigen::Vector3i::Zero();
  Eigen::Vector3d weights = Eigen::Vector3d::Constant(1.0 / 3.0);
  bool behind = false;
};

/// The general appearance-mimicking problem. Coordinates in any unit (the solve normalises them).
struct AmsProblem {
  /// The input surface: #V by 3 vertices, #F by 3 triangles. Open, non-manifold, inconsistently
  /// oriented meshes are fine; zero-area triangles add nothing to L or A.
  ReliefMesh surface;
  /// Perspective: the rays leave this point, lambda is the distance from it (no vertex may be
  /// at it). Empty: orthographic.
  std::optional<Eigen::Vector3d> viewpoint;
  /// Orthographic: the rays' common direction, from the viewer into the scene (any length > 0);
  /// lambda is the coordinate along it, v = v^0 + (lambda - lambda^0) d. Unused in perspective.
  Eigen::Vector3d direction = -Eigen::Vector3d::UnitZ();
  /// #V bounds on lambda, in the unit of the coordinates (+-infinity allowed); empty = none.
  Eigen::VectorXd lower, upper;
  /// #V weights w_i >= 0; empty = all 1.
  Eigen::VectorXd weights;
  /// (vertex, lambda) pairs held exactly; at least one (the energy is blind to a global scale in
  /// perspective and to a translation along the view in the orthographic case).
  std::vector<std::pair<int, double>> fixed;
  std::vector<AmsOrderConstraint> order;
};

/// The convex QP min E subject to the bounds and the order rows, in the displacement
/// lambda - lambda^0, solved by ADMM (OSQP's splitting) on one CHOLMOD factorisation of
/// Q + sigma I + rho C^T C, refactorised only when rho is adapted, then polished: the active set
/// the ADMM found is held at its bounds and the rest solved exactly, constraints it breaks are
/// held and it is solved again (a few rounds), and the result is kept if it is feasible and no
/// worse than ADMM's (AmsSolution::optimal says whether it is provably the optimum).
struct AmsSolverOptions {
  int max_iterations = 4000;
  /// Stop when the primal and dual residuals are below tolerance times their scale (OSQP's
  /// relative criterion, the coordinates normalised to a unit bounding radius).
  double tolerance = 1e-5;
  /// Initial rho, relative to the mean diagonal of the (normalised) energy; adapted from the
  /// ratio of the residuals every 25 iterations, at most max_refactorisations times.
  double rho = 0.1;
  int max_refactorisations = 6;
  double relaxation = 1.6;  ///< ADMM over-relaxation alpha in (0, 2).
  bool polish = true;
};

/// What solve_appearance_mimicking found.
struct AmsSolution {
  Points3 vertices;        ///< #V by 3: the deformed surface, v_i = o + lambda_i d_i.
  Eigen::VectorXd lambda;  ///< #V: within the bounds exactly; fixed vertices exactly as asked.
  double energy = 0;       ///< E(lambda) in the problem's units (length^2 / area: unitless).
  int iterations = 0;
  int factorisations = 0;  ///< Including the polish's.
  bool converged = false;  ///< ADMM met the tolerance (else it stopped at max_iterations).
  /// The polish found a feasible point no worse than ADMM's (bounds exact, order rows to 1e-9)
  /// and it was kept.
  bool polished = false;
  /// The polished point satisfies the optimality conditions (multipliers of the right signs):
  /// it is the QP's optimum, not only an improvement.
  bool optimal = false;
  /// Largest violation of an order row by lambda, in the coordinates' unit (0 if none).
  double order_violation = 0;
  double setup_seconds = 0, factor_seconds = 0, iterate_seconds = 0;
};

/// Checks and solves the problem.
/// \throw InvalidInputError for a surface without triangles, indices out of range, non-finite
///        coordinates, arrays of the wrong size, lower > upper, negative weights, no fixed
///        vertex or a fixed value outside its bounds, a viewpoint on a vertex, a zero direction,
///        bad order rows or solver options (parameters "surface", "lower", "weights", "fixed",
///        "viewpoint", "direction", "order", "solver.*").
/// \throw SolverError if CHOLMOD cannot factorise the system.
AmsSolution solve_appearance_mimicking(const AmsProblem& problem,
                                       const AmsSolverOptions& options = {});

/// The bas-relief problem of a model seen from a view.
struct Schuller2014Options {
  /// Thickness of the relief slab along the view, in pixels of the view's render (the frame
  /// render_model fits to the model with options' size and margin). 0 = 4% of the frame's
  /// longer side (as Sun2009Options::height).
  double height = 0;
  /// Viewpoint distance from the centre of the model's bounding box, in multiples of its
  /// bounding radius (> 1), on the view's axis; 0 = orthographic (the default: the render stage,
  /// and the relief's heightmap, look orthographically, so parallel rays keep every vertex
  /// over its pixel and the silhouette exactly the render's).
  double view_distance = 0;
  /// Weight of vertices not visible from the view (hidden by the model itself); visible ones
  /// weigh 1. The digest's 0.1 (CSC419-AMS).
  double occluded_weight = 0.1;
  /// Depth order: each visible vertex stays in front of the first surface behind it on its ray,
  /// each hidden one behind its nearest occluder (so what is seen stays seen).
  bool depth_order = true;
  AmsSolverOptions solver;
};

/// The outcome of schuller2014.
struct Schuller2014Result {
  ReliefMesh deformed;    ///< The model deformed, in model coordinates, the same triangles.
  AmsSolution solution;   ///< Its vertices are deformed.vertices.
  double thickness = 0;   ///< The slab's thickness in model units.
  double pixel_size = 0;  ///< Model units per pixel of the view's frame.
  std::size_t visible_vertices = 0;
  std::size_t order_constraints = 0;
  /// Mean angle in degrees between input and output vertex normals (angle-weighted), over the
  /// visible vertices, weighted by their areas: the appearance error seen at the vertices.
  double mean_normal_deviation_deg = 0;
  double visibility_seconds = 0;
};

/// Checks options before any work.
/// \throw InvalidInputError naming the field ("schuller.height", "schuller.view_distance",
///        "schuller.occluded_weight", "schuller.solver.tolerance", ...).
void validate(const Schuller2014Options& options);

/// Schüller et al. 2014 on a model seen from `view` (render.h's views, up axis, size, margin):
/// lambda measured along the view's axis (or from the viewpoint); the slab's front is the
/// model's nearest vertex, which is fixed where it is; every vertex's bounds are the slab
/// [front, front + thickness] along the axis (lambda_min = d0 / (d . a) in perspective); weights
/// from visibility (Embree ray casts from each vertex toward the viewer); depth-order rows from
/// the same rays. The model's other connected components float within the slab.
/// \throw InvalidInputError as validate, render_model (empty, non-finite, flat model; a view
///        along the up vector) or solve_appearance_mimicking; SolverError.
Schuller2014Result schuller2014(const ReliefMesh& model, const RenderOptions& view,
                                const Schuller2014Options& options = {});

}  // namespace basrelief
