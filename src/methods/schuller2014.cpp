// Schüller, Panozzo, Sorkine-Hornung 2014, appearance-mimicking surfaces (schuller2014.h): the
// energy of the authors' createAMS.m in the displacement along the rays, a convex QP solved by
// ADMM on one CHOLMOD factorisation, then polished on the active set; visibility and depth order
// from Embree ray casts.
#include "basrelief/schuller2014.h"

#include <embree3/rtcore.h>

#include <Eigen/CholmodSupport>
#include <Eigen/Geometry>
#include <Eigen/Sparse>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <string>

#include "core/ray_scene.h"

namespace basrelief {

namespace {

using SpMat = Eigen::SparseMatrix<double>;
using Clock = std::chrono::steady_clock;
// Simplicial, not supernodal: the supernodal solve runs on BLAS, and Debian's reference BLAS made
// each ADMM step 1.6 times slower (demosthenes, 530 steps: 6.0 s against 3.8 s; perf: 76% in
// dgemv and dtrsv).
using Llt = Eigen::CholmodSimplicialLLT<SpMat, Eigen::Lower>;
constexpr double kInf = std::numeric_limits<double>::infinity();

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

std::string str(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.6g", v);
  return text;
}

// The cotangent Laplacian, positive semi-definite (L_ij = -(cot a + cot b) / 2, rows summing to
// 0), and barycentric vertex areas (a third of each incident triangle: robust where the mixed
// Voronoi area of libigl's massmatrix needs non-degenerate, well-shaped triangles).
void cotan_laplacian(const Points3& p, const Triangles& t, SpMat& laplacian,
                     Eigen::VectorXd& area) {
  const Eigen::Index n = p.rows();
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(static_cast<std::size_t>(t.rows()) * 12);
  area = Eigen::VectorXd::Zero(n);
  // Slivers' cotangents grow without bound and would let one triangle dominate its vertices'
  // rows; the clamp leaves every reasonable triangle (angles above 0.06 degrees) untouched.
  constexpr double kMaxCot = 1e3;
  for (Eigen::Index f = 0; f < t.rows(); ++f) {
    const int v[3] = {t(f, 0), t(f, 1), t(f, 2)};
    if (v[0] == v[1] || v[1] == v[2] || v[0] == v[2]) continue;
    const Eigen::Vector3d a = p.row(v[0]).transpose(), b = p.row(v[1]).transpose(),
                          c = p.row(v[2]).transpose();
    const double twice_area = (b - a).cross(c - a).norm();
    const double longest =
        std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
    if (!(twice_area > 1e-12 * longest)) continue;  // zero area: no angles to speak of
    const Eigen::Vector3d q[3] = {a, b, c};
    for (int k = 0; k < 3; ++k) {
      const int i = v[(k + 1) % 3], j = v[(k + 2) % 3];
      const Eigen::Vector3d u = q[(k + 1) % 3] - q[k], w = q[(k + 2) % 3] - q[k];
      const double half_cot = 0.5 * std::clamp(u.dot(w) / twice_area, -kMaxCot, kMaxCot);
      entries.emplace_back(i, j, -half_cot);
      entries.emplace_back(j, i, -half_cot);
      entries.emplace_back(i, i, half_cot);
      entries.emplace_back(j, j, half_cot);
      area[v[k]] += twice_area / 6.0;
    }
  }
  laplacian.resize(n, n);
  laplacian.setFromTriplets(entries.begin(), entries.end());
}

SpMat selection(const std::vector<int>& columns, Eigen::Index n) {
  SpMat s(n, static_cast<Eigen::Index>(columns.size()));
  std::vector<Eigen::Triplet<double>> e;
  e.reserve(columns.size());
  for (std::size_t k = 0; k < columns.size(); ++k)
    e.emplace_back(columns[k], static_cast<int>(k), 1.0);
  s.setFromTriplets(e.begin(), e.end());
  return s;
}

void factorise(Llt& llt, const SpMat& k, bool analyse) {
  if (analyse) llt.analyzePattern(k);
  llt.factorize(k);
  if (llt.info() != Eigen::Success)
    throw SolverError("CHOLMOD could not factorise the appearance-mimicking system (" +
                      std::to_string(k.rows()) + " unknowns)");
}

void check_problem(const AmsProblem& pb, const AmsSolverOptions& o) {
  const Points3& v = pb.surface.vertices;
  const Triangles& t = pb.surface.triangles;
  const Eigen::Index n = v.rows();
  if (t.rows() == 0 || n == 0) throw InvalidInputError("the surface has no triangles", "surface");
  if (!v.allFinite())
    throw InvalidInputError("the surface has NaN or infinite coordinates", "surface");
  if (t.minCoeff() < 0 || t.maxCoeff() >= n)
    throw InvalidInputError("a triangle of the surface refers to a vertex out of range (it has " +
                                std::to_string(n) + " vertices)",
                            "surface");
  for (const auto& [array, name] :
       {std::pair{&pb.lower, "lower"}, {&pb.upper, "upper"}, {&pb.weights, "weights"}})
    if (array->size() != 0 && array->size() != n)
      throw InvalidInputError(std::string(name) + " has " + std::to_string(array->size()) +
                                  " values for " + std::to_string(n) + " vertices",
                              name);
  for (Eigen::Index i = 0; i < pb.lower.size(); ++i)
    if (std::isnan(pb.lower[i])) throw InvalidInputError("a lower bound is NaN", "lower");
  for (Eigen::Index i = 0; i < pb.upper.size(); ++i)
    if (std::isnan(pb.upper[i])) throw InvalidInputError("an upper bound is NaN", "upper");
  if (pb.lower.size() && pb.upper.size())
    for (Eigen::Index i = 0; i < n; ++i)
      if (pb.lower[i] > pb.upper[i])
        throw InvalidInputError("vertex " + std::to_string(i) + "'s lower bound " +
                                    str(pb.lower[i]) + " is above its upper bound " +
                                    str(pb.upper[i]),
                                "lower");
  for (Eigen::Index i = 0; i < pb.weights.size(); ++i)
    if (!(pb.weights[i] >= 0 && std::isfinite(pb.weights[i])))
      throw InvalidInputError("weights must be finite and >= 0 (vertex " + std::to_string(i) +
                                  ": " + str(pb.weights[i]) + ")",
                              "weights");
  if (pb.fixed.empty())
    throw InvalidInputError(
        "at least one vertex must be fixed (the energy does not see a global scale or shift)",
        "fixed");
  for (const auto& [i, value] : pb.fixed) {
    if (i < 0 || i >= n)
      throw InvalidInputError("fixed vertex " + std::to_string(i) + " is out of range", "fixed");
    if (!std::isfinite(value) || (pb.lower.size() && value < pb.lower[i]) ||
        (pb.upper.size() && value > pb.upper[i]))
      throw InvalidInputError("fixed vertex " + std::to_string(i) + "'s value " + str(value) +
                                  " is not finite or outside its bounds",
                              "fixed");
  }
  if (pb.viewpoint) {
    if (!pb.viewpoint->allFinite())
      throw InvalidInputError("the viewpoint is not finite", "viewpoint");
    const double scale = (v.colwise().maxCoeff() - v.colwise().minCoeff()).norm();
    for (Eigen::Index i = 0; i < n; ++i)
      if (!((v.row(i).transpose() - *pb.viewpoint).norm() > 1e-9 * scale))
        throw InvalidInputError("the viewpoint lies on vertex " + std::to_string(i), "viewpoint");
  } else if (!(pb.direction.norm() > 0 && pb.direction.allFinite())) {
    throw InvalidInputError("the view direction must be finite and non-zero", "direction");
  }
  for (const AmsOrderConstraint& c : pb.order) {
    if (c.vertex < 0 || c.vertex >= n || c.corners.minCoeff() < 0 || c.corners.maxCoeff() >= n)
      throw InvalidInputError("an order row refers to a vertex out of range", "order");
    if (!c.weights.allFinite())
      throw InvalidInputError("an order row's weights are not finite", "order");
  }
  if (o.max_iterations < 1)
    throw InvalidInputError(
        "max_iterations must be >= 1 (got " + std::to_string(o.max_iterations) + ")",
        "solver.max_iterations");
  if (!(o.tolerance > 0 && o.tolerance < 1))
    throw InvalidInputError("the tolerance must be in (0, 1) (got " + str(o.tolerance) + ")",
                            "solver.tolerance");
  if (!(o.rho > 0 && std::isfinite(o.rho)))
    throw InvalidInputError("rho must be > 0 (got " + str(o.rho) + ")", "solver.rho");
  if (o.max_refactorisations < 0)
    throw InvalidInputError("max_refactorisations must be >= 0", "solver.max_refactorisations");
  if (!(o.relaxation > 0 && o.relaxation < 2))
    throw InvalidInputError("the relaxation must be in (0, 2) (got " + str(o.relaxation) + ")",
                            "solver.relaxation");
}

double inf_norm(const Eigen::VectorXd& v) { return v.size() ? v.lpNorm<Eigen::Infinity>() : 0.0; }

}  // namespace

AmsSolution solve_appearance_mimicking(const AmsProblem& pb, const AmsSolverOptions& o) {
  check_problem(pb, o);
  const auto setup_start = Clock::now();
  AmsSolution out;
  const Points3& v0 = pb.surface.vertices;
  const Eigen::Index n = v0.rows();

  // Normalised to a unit bounding radius around the box's centre, so that rho and the
  // tolerances mean the same at every scale (the digest's scale test).
  const Eigen::RowVector3d lo = v0.colwise().minCoeff(), hi = v0.colwise().maxCoeff();
  const Eigen::RowVector3d centre = 0.5 * (lo + hi);
  const double radius = std::max(0.5 * (hi - lo).norm(), std::numeric_limits<double>::min());
  Points3 p(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) p.row(i) = (v0.row(i) - centre) / radius;

  // Rays: unit directions d_i and the input's lambda^0 (in the caller's units).
  Points3 dir(n, 3);
  Eigen::VectorXd lambda0(n);
  if (pb.viewpoint) {
    for (Eigen::Index i = 0; i < n; ++i) {
      const Eigen::RowVector3d r = v0.row(i) - pb.viewpoint->transpose();
      lambda0[i] = r.norm();
      dir.row(i) = r / lambda0[i];
    }
  } else {
    const Eigen::RowVector3d d = pb.direction.normalized().transpose();
    for (Eigen::Index i = 0; i < n; ++i) {
      dir.row(i) = d;
      lambda0[i] = v0.row(i).dot(d);
    }
  }

  SpMat laplacian;
  Eigen::VectorXd area;
  cotan_laplacian(p, pb.surface.triangles, laplacian, area);
  // 1 / A_i weighs each row; a vertex whose triangles are all slivers would weigh without bound.
  const double mean_area = area.sum() / std::max<double>(1, (area.array() > 0).count());
  // theta_i = (L v^0)_i / lambda^0_i, the scale-invariant Laplacian's target (normalised units:
  // lambda^0 / radius); 0 in the orthographic limit.
  Points3 theta = Points3::Zero(n, 3);
  if (pb.viewpoint) {
    const Points3 lp = laplacian * p;
    for (Eigen::Index i = 0; i < n; ++i) theta.row(i) = lp.row(i) / (lambda0[i] / radius);
  }
  // F (3n x n): row (i, k) is s_i ((L (delta . d))_ik - delta_i theta_ik), s_i = w_i / sqrt(A_i).
  Eigen::VectorXd s(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double w = pb.weights.size() ? pb.weights[i] : 1.0;
    s[i] = area[i] > 0 ? w / std::sqrt(std::max(area[i], 1e-2 * mean_area)) : 0.0;
  }
  std::vector<Eigen::Triplet<double>> fe;
  fe.reserve(static_cast<std::size_t>(laplacian.nonZeros()) * 3 + static_cast<std::size_t>(n) * 3);
  for (int j = 0; j < laplacian.outerSize(); ++j)
    for (SpMat::InnerIterator it(laplacian, j); it; ++it) {
      const Eigen::Index i = it.row();
      if (s[i] == 0) continue;
      for (int k = 0; k < 3; ++k)
        fe.emplace_back(static_cast<int>(3 * i + k), j, s[i] * it.value() * dir(j, k));
    }
  if (pb.viewpoint)
    for (Eigen::Index i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k)
        if (s[i] != 0)
          fe.emplace_back(static_cast<int>(3 * i + k), static_cast<int>(i), -s[i] * theta(i, k));
  SpMat f(3 * n, n);
  f.setFromTriplets(fe.begin(), fe.end());
  const SpMat q_full = SpMat(f.transpose() * f).pruned();

  // Unknowns: the displacement delta = lambda - lambda^0 of the free vertices, normalised.
  std::vector<int> fixed_of(static_cast<std::size_t>(n), 0);
  Eigen::VectorXd delta_fixed = Eigen::VectorXd::Zero(n);
  for (const auto& [i, value] : pb.fixed) {
    fixed_of[static_cast<std::size_t>(i)] = 1;
    delta_fixed[i] = (value - lambda0[i]) / radius;
  }
  std::vector<int> free;
  std::vector<int> free_index(static_cast<std::size_t>(n), -1);
  for (Eigen::Index i = 0; i < n; ++i)
    if (!fixed_of[static_cast<std::size_t>(i)]) {
      free_index[static_cast<std::size_t>(i)] = static_cast<int>(free.size());
      free.push_back(static_cast<int>(i));
    }
  const Eigen::Index nf = static_cast<Eigen::Index>(free.size());
  const SpMat sel = selection(free, n);
  SpMat q = SpMat(sel.transpose() * q_full * sel);
  Eigen::VectorXd lin = sel.transpose() * (q_full * delta_fixed);
  // Cost scaling (as OSQP's): the energy's diagonal near 1, so that rho is a relative value.
  double mean_diag = 0;
  for (Eigen::Index i = 0; i < nf; ++i) mean_diag += q.coeff(i, i);
  mean_diag = nf ? mean_diag / static_cast<double>(nf) : 1.0;
  const double cost_scale = mean_diag > 0 ? 1.0 / mean_diag : 1.0;
  q *= cost_scale;
  lin *= cost_scale;

  // Constraints C x in [l, u]: the free vertices' boxes, then the order rows.
  Eigen::VectorXd box_lo(nf), box_hi(nf);
  for (Eigen::Index k = 0; k < nf; ++k) {
    const int i = free[static_cast<std::size_t>(k)];
    box_lo[k] = pb.lower.size() ? (pb.lower[i] - lambda0[i]) / radius : -kInf;
    box_hi[k] = pb.upper.size() ? (pb.upper[i] - lambda0[i]) / radius : kInf;
  }
  std::vector<Eigen::Triplet<double>> de;
  std::vector<double> order_hi;
  for (const AmsOrderConstraint& c : pb.order) {
    // In front: lambda_v - sum w lambda_corner <= 0; behind: the row negated.
    const double sign = c.behind ? -1.0 : 1.0;
    const int idx[4] = {c.vertex, c.corners[0], c.corners[1], c.corners[2]};
    const double coef[4] = {sign, -sign * c.weights[0], -sign * c.weights[1], -sign * c.weights[2]};
    double rhs = 0;
    bool any_free = false;
    for (int k = 0; k < 4; ++k) {
      rhs -= coef[k] * lambda0[idx[k]] / radius;
      if (fixed_of[static_cast<std::size_t>(idx[k])])
        rhs -= coef[k] * delta_fixed[idx[k]];
      else
        any_free = true;
    }
    if (!any_free) continue;
    const int row = static_cast<int>(order_hi.size());
    for (int k = 0; k < 4; ++k)
      if (!fixed_of[static_cast<std::size_t>(idx[k])])
        de.emplace_back(row, free_index[static_cast<std::size_t>(idx[k])], coef[k]);
    order_hi.push_back(rhs);
  }
  const Eigen::Index no = static_cast<Eigen::Index>(order_hi.size());
  SpMat d(no, nf);
  d.setFromTriplets(de.begin(), de.end());  // repeated corners add up
  const Eigen::VectorXd d_hi = Eigen::Map<const Eigen::VectorXd>(order_hi.data(), no);
  // D^T explicitly, column-major: Eigen runs a transposed (row-major) product in an OpenMP
  // parallel region, whose start and barrier cost more than the product itself here (62% of the
  // time on the loaded 2-core machine, measured with perf).
  const SpMat dt = SpMat(d.transpose());
  // The order rows are factorised in (rho D^T D): each couples a vertex with a triangle on the
  // far side of the model, which adds fill, but linearising them instead (a proximal term
  // rho |D|^2 |x - x_k|^2 / 2, the system Q + (sigma + rho + rho tau) I) took three times the
  // iterations for a fifth less time per iteration (demosthenes: 1620 against 530 iterations).
  const SpMat dtd = SpMat(dt * d);
  SpMat eye(nf, nf);
  eye.setIdentity();
  out.setup_seconds = seconds_since(setup_start);

  // ADMM (OSQP's iteration: Stellato et al. 2020, Algorithm 1) with x = delta, z = C x.
  const double sigma = 1e-6;
  double rho = o.rho;
  auto system = [&](double r) { return SpMat(q + (sigma + r) * eye + r * dtd); };
  Llt llt;
  const auto factor_start = Clock::now();
  factorise(llt, system(rho), true);
  out.factor_seconds += seconds_since(factor_start);
  out.factorisations = 1;
  const auto iterate_start = Clock::now();
  Eigen::VectorXd x = Eigen::VectorXd::Zero(nf);
  Eigen::VectorXd zb = x.cwiseMax(box_lo).cwiseMin(box_hi), yb = Eigen::VectorXd::Zero(nf);
  Eigen::VectorXd zo = (d * x).cwiseMin(d_hi), yo = Eigen::VectorXd::Zero(no);
  const double alpha = o.relaxation, eps = o.tolerance;
  int refactorisations = 0;
  for (int it = 1; it <= o.max_iterations; ++it) {
    const Eigen::VectorXd rhs = sigma * x - lin + (rho * zb - yb) + dt * (rho * zo - yo);
    const Eigen::VectorXd xt = llt.solve(rhs);
    const Eigen::VectorXd zt_o = d * xt;
    x = alpha * xt + (1 - alpha) * x;
    const Eigen::VectorXd hb = alpha * xt + (1 - alpha) * zb;
    const Eigen::VectorXd ho = alpha * zt_o + (1 - alpha) * zo;
    const Eigen::VectorXd nzb = (hb + yb / rho).cwiseMax(box_lo).cwiseMin(box_hi);
    const Eigen::VectorXd nzo = (ho + yo / rho).cwiseMin(d_hi);
    yb += rho * (hb - nzb);
    yo += rho * (ho - nzo);
    zb = nzb;
    zo = nzo;
    out.iterations = it;
    if (it % 10 != 0 && it != o.max_iterations) continue;
    // Residuals and their scales (OSQP's relative criterion).
    const Eigen::VectorXd dx = d * x;
    const double r_prim = std::max(inf_norm(x - zb), inf_norm(dx - zo));
    const Eigen::VectorXd qx = q * x, cty = yb + dt * yo;
    const double r_dual = inf_norm(qx + lin + cty);
    const double scale_prim = std::max({inf_norm(x), inf_norm(dx), inf_norm(zb), inf_norm(zo)});
    const double scale_dual = std::max({inf_norm(qx), inf_norm(cty), inf_norm(lin)});
    if (r_prim <= eps * (1 + scale_prim) && r_dual <= eps * (1 + scale_dual)) {
      out.converged = true;
      break;
    }
    if (it % 50 == 0 && refactorisations < o.max_refactorisations) {
      const double ratio = std::sqrt((r_prim / std::max(scale_prim, 1e-30)) /
                                     std::max(r_dual / std::max(scale_dual, 1e-30), 1e-30));
      const double next = std::clamp(rho * ratio, 1e-6, 1e6);
      if (next > 5 * rho || next < 0.2 * rho) {
        rho = next;
        const auto t = Clock::now();
        factorise(llt, system(rho), false);
        out.factor_seconds += seconds_since(t);
        ++out.factorisations;
        ++refactorisations;
      }
    }
  }
  Eigen::VectorXd delta = x.cwiseMax(box_lo).cwiseMin(box_hi);

  // Polish: hold the active bounds and order rows, solve the rest exactly; then, as a
  // primal-dual active-set method, release those whose multipliers have the wrong sign and hold
  // what left its bounds, a few rounds. Kept only if it is the optimum: feasible, multipliers of
  // the right signs. The equality rows enter through a regularised KKT system (its Schur
  // complement Q + D^T D / eps, positive definite, so CHOLMOD's LL^T factorises it) with
  // iterative refinement on the exact one, as OSQP polishes.
  if (o.polish && nf > 0) {
    std::vector<int> side(static_cast<std::size_t>(nf), 0);  // -1 lower, +1 upper, 0 inactive
    for (Eigen::Index k = 0; k < nf; ++k)
      side[static_cast<std::size_t>(k)] = zb[k] - box_lo[k] < -yb[k]  ? -1
                                          : box_hi[k] - zb[k] < yb[k] ? 1
                                                                      : 0;
    std::vector<std::uint8_t> row_active(static_cast<std::size_t>(no), 0);
    for (Eigen::Index r = 0; r < no; ++r)
      row_active[static_cast<std::size_t>(r)] = d_hi[r] - zo[r] < yo[r];
    Eigen::VectorXd start = x;
    constexpr double kEps = 1e-7;
    // Held order rows together with held bounds over-determine the system on the shared models
    // (the rounds then diverge); polishing is for the bounds alone.
    const bool rows_held = std::find(row_active.begin(), row_active.end(), 1) != row_active.end();
    for (int round = 0; round < (rows_held ? 0 : 4); ++round) {
      std::vector<int> inactive, rows;
      Eigen::VectorXd candidate = Eigen::VectorXd::Zero(nf);
      for (Eigen::Index k = 0; k < nf; ++k) {
        const int sd = side[static_cast<std::size_t>(k)];
        if (sd == 0) inactive.push_back(static_cast<int>(k));
        candidate[k] = sd < 0 ? box_lo[k] : sd > 0 ? box_hi[k] : 0.0;
      }
      for (Eigen::Index r = 0; r < no; ++r)
        if (row_active[static_cast<std::size_t>(r)]) rows.push_back(static_cast<int>(r));
      const SpMat sr = SpMat(selection(rows, no).transpose());
      const SpMat da = sr * d;  // active rows, all columns
      Eigen::VectorXd mu = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(rows.size()));
      if (!inactive.empty()) {
        const SpMat si = selection(inactive, nf);
        const SpMat qii = SpMat(si.transpose() * q * si);
        const SpMat dai = da * si;
        Eigen::VectorXd xi = si.transpose() * start;
        const Eigen::VectorXd r1 = -(si.transpose() * (lin + q * candidate));
        const Eigen::VectorXd r2 = sr * d_hi - da * candidate;
        // The shift keeps a floating component (no bound, no fixed vertex) factorisable; the
        // refinement removes its effect elsewhere and leaves such a component where ADMM put it.
        SpMat m = SpMat(qii + (1.0 / kEps) * SpMat(dai.transpose() * dai));
        for (Eigen::Index k = 0; k < m.rows(); ++k) m.coeffRef(k, k) += 1e-9;
        Llt polish;
        const auto t = Clock::now();
        bool factored = true;
        try {
          factorise(polish, m, true);
        } catch (const SolverError&) {
          factored = false;
        }
        out.factor_seconds += seconds_since(t);
        ++out.factorisations;
        if (!factored) break;
        for (int step = 0; step < 8; ++step) {
          const Eigen::VectorXd res1 = r1 - qii * xi - dai.transpose() * mu;
          const Eigen::VectorXd res2 = r2 - dai * xi;
          const Eigen::VectorXd dx = polish.solve(res1 + dai.transpose() * res2 / kEps);
          mu += (dai * dx - res2) / kEps;
          xi += dx;
        }
        candidate += si * xi;
      }
      // Multipliers: y = -(grad + D_A^T mu) >= 0 at an upper bound, <= 0 at a lower one; the
      // order rows' mu >= 0.
      const Eigen::VectorXd grad = q * candidate + lin + da.transpose() * mu;
      const double tol_grad = 1e-9 * std::max(1.0, inf_norm(grad) + inf_norm(lin));
      const double tol_x = 1e-9 * (1 + inf_norm(candidate));
      // Constraints the candidate breaks are held from now on (only added: releasing by the
      // multipliers' signs, the full primal-dual active-set step, cycles on this energy).
      bool changed = false;
      for (Eigen::Index k = 0; k < nf; ++k) {
        int& sd = side[static_cast<std::size_t>(k)];
        if (sd == 0 && candidate[k] < box_lo[k] - tol_x) {
          sd = -1;
          changed = true;
        } else if (sd == 0 && candidate[k] > box_hi[k] + tol_x) {
          sd = 1;
          changed = true;
        }
      }
      const Eigen::VectorXd dx_all = d * candidate;
      for (Eigen::Index r = 0; r < no; ++r)
        if (!row_active[static_cast<std::size_t>(r)] && dx_all[r] > d_hi[r] + tol_x) {
          row_active[static_cast<std::size_t>(r)] = 1;
          changed = true;
        }
      start = candidate;
      if (changed) continue;
      // Feasible. Kept if it is no worse than ADMM's answer; the optimum if the multipliers of
      // everything held have the right signs.
      const Eigen::VectorXd admm = x.cwiseMax(box_lo).cwiseMin(box_hi);
      const double e_polish = candidate.dot(q * candidate) + 2 * lin.dot(candidate);
      const double e_admm = admm.dot(q * admm) + 2 * lin.dot(admm);
      if (e_polish > e_admm + 1e-12 * std::max(1.0, std::abs(e_admm))) break;
      bool optimal = (mu.array() >= -tol_grad).all();
      for (Eigen::Index k = 0; k < nf && optimal; ++k) {
        const int sd = side[static_cast<std::size_t>(k)];
        optimal = sd == 0 || sd * -grad[k] >= -tol_grad;
      }
      out.optimal = optimal;
      delta = candidate.cwiseMax(box_lo).cwiseMin(box_hi);
      out.polished = true;
      break;
    }
  }
  out.iterate_seconds = seconds_since(iterate_start) - 0.0;

  // Back to the caller's units, moving from the input so that a zero displacement is exact.
  Eigen::VectorXd disp = delta_fixed * radius;
  for (Eigen::Index k = 0; k < nf; ++k) disp[free[static_cast<std::size_t>(k)]] = delta[k] * radius;
  out.lambda = lambda0 + disp;
  for (const auto& [i, value] : pb.fixed) out.lambda[i] = value;
  out.vertices = v0;
  for (Eigen::Index i = 0; i < n; ++i) out.vertices.row(i) += disp[i] * dir.row(i);
  const Eigen::VectorXd dn = disp / radius;
  out.energy = dn.dot(q_full * dn);
  for (const AmsOrderConstraint& c : pb.order) {
    const double sign = c.behind ? -1.0 : 1.0;
    const double row =
        sign * (out.lambda[c.vertex] - c.weights[0] * out.lambda[c.corners[0]] -
                c.weights[1] * out.lambda[c.corners[1]] - c.weights[2] * out.lambda[c.corners[2]]);
    out.order_violation = std::max(out.order_violation, row);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// The bas-relief problem of a model seen from a view.

void validate(const Schuller2014Options& o) {
  if (!(o.height >= 0 && std::isfinite(o.height)))
    throw InvalidInputError("the slab thickness must be >= 0 pixels (got " + str(o.height) + ")",
                            "schuller.height");
  if (!(o.view_distance == 0 || (o.view_distance > 1 && std::isfinite(o.view_distance))))
    throw InvalidInputError(
        "the view distance must be 0 (orthographic) or more than 1 bounding radius (got " +
            str(o.view_distance) + ")",
        "schuller.view_distance");
  if (!(o.occluded_weight >= 0 && o.occluded_weight <= 1))
    throw InvalidInputError(
        "the occluded vertices' weight must be in [0, 1] (got " + str(o.occluded_weight) + ")",
        "schuller.occluded_weight");
  AmsProblem probe;
  probe.surface.vertices = Points3::Zero(3, 3);
  probe.surface.vertices(1, 0) = probe.surface.vertices(2, 1) = 1;
  probe.surface.triangles = Triangles(1, 3);
  probe.surface.triangles << 0, 1, 2;
  probe.fixed = {{0, 0.0}};
  try {
    check_problem(probe, o.solver);
  } catch (const InvalidInputError& e) {
    throw InvalidInputError(e.what(), "schuller." + e.parameter());
  }
}

namespace {

// Angle-weighted unit vertex normals (zero where no triangle has an area).
Points3 vertex_normals(const Points3& v, const Triangles& t) {
  Points3 n = Points3::Zero(v.rows(), 3);
  for (Eigen::Index f = 0; f < t.rows(); ++f) {
    const Eigen::Vector3d p[3] = {v.row(t(f, 0)).transpose(), v.row(t(f, 1)).transpose(),
                                  v.row(t(f, 2)).transpose()};
    const Eigen::Vector3d c = (p[1] - p[0]).cross(p[2] - p[0]);
    if (!(c.norm() > 0)) continue;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d e1 = p[(k + 1) % 3] - p[k], e2 = p[(k + 2) % 3] - p[k];
      if (!(e1.norm() > 0 && e2.norm() > 0)) continue;
      const double angle = std::acos(std::clamp(e1.normalized().dot(e2.normalized()), -1.0, 1.0));
      n.row(t(f, k)) += angle * c.normalized().transpose();
    }
  }
  for (Eigen::Index i = 0; i < n.rows(); ++i)
    if (n.row(i).norm() > 0) n.row(i).normalize();
  return n;
}

}  // namespace

Schuller2014Result schuller2014(const ReliefMesh& model, const RenderOptions& view,
                                const Schuller2014Options& options) {
  validate(options);
  const auto start = Clock::now();
  const Points3& v = model.vertices;
  const Triangles& t = model.triangles;
  const Eigen::Index n = v.rows(), nf = t.rows();
  if (nf == 0 || n == 0) throw InvalidInputError("the model has no triangles");
  if (!v.allFinite()) throw InvalidInputError("the model has NaN or infinite coordinates");
  if (t.minCoeff() < 0 || t.maxCoeff() >= n)
    throw InvalidInputError("a triangle of the model refers to a vertex out of range");
  if (view.size < 8 || view.size > 16384)
    throw InvalidInputError(
        "the image size must be between 8 and 16384 pixels (got " + std::to_string(view.size) + ")",
        "size");
  if (!(view.margin >= 0 && view.margin < 0.45))
    throw InvalidInputError("the margin must be in [0, 0.45)", "margin");
  const ViewFrame frame = view_frame(view);
  const Eigen::Vector3d axis = -frame.back;  // into the scene

  // The frame render_model fits: the model's larger extent across the view, with the margins.
  double xlo = kInf, xhi = -kInf, ylo = kInf, yhi = -kInf;
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d p = v.row(i).transpose();
    xlo = std::min(xlo, p.dot(frame.right));
    xhi = std::max(xhi, p.dot(frame.right));
    ylo = std::min(ylo, p.dot(frame.up));
    yhi = std::max(yhi, p.dot(frame.up));
  }
  const double extent = std::max(xhi - xlo, yhi - ylo);
  if (!(extent > 0)) throw InvalidInputError("the model has zero size in this view");
  Schuller2014Result result;
  result.pixel_size = extent / (1.0 - 2.0 * view.margin) / view.size;
  const double height_px = options.height > 0 ? options.height : 0.04 * view.size;
  result.thickness = height_px * result.pixel_size;

  AmsProblem pb;
  pb.surface = model;
  const Eigen::RowVector3d lo = v.colwise().minCoeff(), hi = v.colwise().maxCoeff();
  const Eigen::Vector3d centre = (0.5 * (lo + hi)).transpose();
  const double radius = 0.5 * (hi - lo).norm();
  if (options.view_distance > 0)
    pb.viewpoint = centre + options.view_distance * radius * frame.back;
  pb.direction = axis;
  // Depth along the axis, and the slab [front, front + thickness] behind the nearest vertex.
  Eigen::VectorXd depth(n);
  for (Eigen::Index i = 0; i < n; ++i)
    depth[i] =
        (v.row(i).transpose() - (pb.viewpoint ? *pb.viewpoint : Eigen::Vector3d::Zero())).dot(axis);
  Eigen::Index nearest = 0;
  const double front = depth.minCoeff(&nearest);
  pb.lower.resize(n);
  pb.upper.resize(n);
  Eigen::VectorXd lambda0(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (pb.viewpoint) {
      const Eigen::Vector3d r = v.row(i).transpose() - *pb.viewpoint;
      lambda0[i] = r.norm();
      const double cosine = r.normalized().dot(axis);  // > 0: the viewpoint is outside the box
      pb.lower[i] = front / cosine;
      pb.upper[i] = (front + result.thickness) / cosine;
    } else {
      lambda0[i] = depth[i];
      pb.lower[i] = front;
      pb.upper[i] = front + result.thickness;
    }
  }
  pb.fixed = {{static_cast<int>(nearest), lambda0[nearest]}};
  // The nearest vertex's own bound, exact: rounding of the division must not put it outside.
  pb.lower[nearest] = std::min(pb.lower[nearest], lambda0[nearest]);
  pb.upper[nearest] = std::max(pb.upper[nearest], lambda0[nearest]);

  // Visibility and depth order, ray cast in coordinates normalised as render_model's are
  // (Embree works in float).
  const auto vis_start = Clock::now();
  Points3 q(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) q.row(i) = (v.row(i) - centre.transpose()) / radius;
  const detail::RayScene rays(n, t, [&](float* xyz) {
    for (Eigen::Index i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k) xyz[3 * i + k] = static_cast<float>(q(i, k));
  });
  const Eigen::Vector3d eye =
      pb.viewpoint ? Eigen::Vector3d((*pb.viewpoint - centre) / radius) : Eigen::Vector3d::Zero();

  struct Hit {
    int prim = -1;
    double u = 0, w = 0;
  };
  // The first triangle along the ray from vertex i that is not one of i's own.
  auto first_hit = [&](Eigen::Index i, const Eigen::Vector3d& dir, double far) {
    Hit h;
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    float tnear = 1e-6f;
    for (int attempt = 0; attempt < 16; ++attempt) {
      RTCRayHit rh{};
      rh.ray.org_x = static_cast<float>(q(i, 0));
      rh.ray.org_y = static_cast<float>(q(i, 1));
      rh.ray.org_z = static_cast<float>(q(i, 2));
      rh.ray.dir_x = static_cast<float>(dir.x());
      rh.ray.dir_y = static_cast<float>(dir.y());
      rh.ray.dir_z = static_cast<float>(dir.z());
      rh.ray.tnear = tnear;
      rh.ray.tfar = static_cast<float>(far);
      rh.ray.mask = ~0u;
      rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
      rtcIntersect1(rays.scene(), &context, &rh);
      if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return h;
      const int f = static_cast<int>(rh.hit.primID);
      if (t(f, 0) != i && t(f, 1) != i && t(f, 2) != i) {
        h.prim = f;
        h.u = rh.hit.u;
        h.w = rh.hit.v;
        return h;
      }
      tnear = std::nextafter(rh.ray.tfar, std::numeric_limits<float>::infinity());
    }
    return h;
  };
  std::vector<std::uint8_t> visible(static_cast<std::size_t>(n), 1);
  std::vector<Hit> order_hit(static_cast<std::size_t>(n));
#pragma omp parallel for schedule(dynamic, 256)
  for (Eigen::Index i = 0; i < n; ++i) {
    Eigen::Vector3d toward =
        pb.viewpoint ? Eigen::Vector3d(eye - q.row(i).transpose()) : Eigen::Vector3d(frame.back);
    const double far = pb.viewpoint ? toward.norm() : 1e30;
    toward.normalize();
    const Hit occluder = first_hit(i, toward, far);
    visible[static_cast<std::size_t>(i)] = occluder.prim < 0;
    if (!options.depth_order) continue;
    order_hit[static_cast<std::size_t>(i)] =
        occluder.prim >= 0 ? occluder : first_hit(i, -toward, 1e30);
  }
  pb.weights = Eigen::VectorXd::Ones(n);
  for (Eigen::Index i = 0; i < n; ++i)
    if (!visible[static_cast<std::size_t>(i)]) pb.weights[i] = options.occluded_weight;
  if (options.depth_order)
    for (Eigen::Index i = 0; i < n; ++i) {
      const Hit& h = order_hit[static_cast<std::size_t>(i)];
      if (h.prim < 0) continue;
      AmsOrderConstraint c;
      c.vertex = static_cast<int>(i);
      c.corners = t.row(h.prim).transpose();
      c.weights = Eigen::Vector3d(1 - h.u - h.w, h.u, h.w);
      c.behind = !visible[static_cast<std::size_t>(i)];  // hidden: stays behind its occluder
      pb.order.push_back(c);
    }
  result.visible_vertices = static_cast<std::size_t>(std::count(visible.begin(), visible.end(), 1));
  result.order_constraints = pb.order.size();
  result.visibility_seconds = seconds_since(vis_start);

  result.solution = solve_appearance_mimicking(pb, options.solver);
  result.deformed.vertices = result.solution.vertices;
  result.deformed.triangles = t;

  // The appearance error at the vertices: input against output normals where the view sees.
  const Points3 n_in = vertex_normals(v, t), n_out = vertex_normals(result.deformed.vertices, t);
  SpMat unused;
  Eigen::VectorXd area;
  cotan_laplacian(q, t, unused, area);
  double sum = 0, weight = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!visible[static_cast<std::size_t>(i)] || !(area[i] > 0)) continue;
    if (!(n_in.row(i).norm() > 0 && n_out.row(i).norm() > 0)) continue;
    const double c = std::clamp(n_in.row(i).dot(n_out.row(i)), -1.0, 1.0);
    sum += area[i] * std::acos(c) * 180.0 / M_PI;
    weight += area[i];
  }
  result.mean_normal_deviation_deg = weight > 0 ? sum / weight : 0.0;
  (void)start;
  return result;
}

}  // namespace basrelief
