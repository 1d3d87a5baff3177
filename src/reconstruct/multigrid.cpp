#include "reconstruct/multigrid.h"

#include <Eigen/SparseCholesky>
#include <algorithm>

namespace basrelief::detail {

namespace {

constexpr Eigen::Index kCoarsest = 2500;  // factorise below this many unknowns
constexpr int kMaxLevels = 24;

struct Level {
  MultigridPreconditioner::Matrix a;
  Eigen::VectorXd inverse_diagonal;
  MultigridPreconditioner::Matrix prolong;      // fine x coarse
  MultigridPreconditioner::Matrix restriction;  // coarse x fine (the transpose)
};

// Bilinear interpolation from the even sites of a width x height lattice to the unknowns at
// `site`. Returns P and fills the coarse unknowns' sites on the (width/2+1) x (height/2+1) lattice.
MultigridPreconditioner::Matrix interpolation(const std::vector<int>& site, int width, int height,
                                              std::vector<int>& coarse_site, int& coarse_width,
                                              int& coarse_height) {
  coarse_width = width / 2 + 1;
  coarse_height = height / 2 + 1;
  struct Weight {
    int coarse;
    double w;
  };
  auto weights_1d = [](int c, Weight out[2]) {
    if (c % 2 == 0) {
      out[0] = {c / 2, 1.0};
      return 1;
    }
    out[0] = {(c - 1) / 2, 0.5};
    out[1] = {(c + 1) / 2, 0.5};
    return 2;
  };
  const std::size_t coarse_total = static_cast<std::size_t>(coarse_width) * coarse_height;
  std::vector<int> coarse_index(coarse_total, -1);
  for (int s : site) {
    Weight wx[2], wy[2];
    const int nx = weights_1d(s % width, wx), ny = weights_1d(s / width, wy);
    for (int i = 0; i < nx; ++i)
      for (int j = 0; j < ny; ++j)
        coarse_index[static_cast<std::size_t>(wy[j].coarse) * coarse_width + wx[i].coarse] = 0;
  }
  coarse_site.clear();
  for (std::size_t s = 0; s < coarse_total; ++s)
    if (coarse_index[s] == 0) {
      coarse_index[s] = static_cast<int>(coarse_site.size());
      coarse_site.push_back(static_cast<int>(s));
    }
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(site.size() * 4);
  for (std::size_t f = 0; f < site.size(); ++f) {
    Weight wx[2], wy[2];
    const int nx = weights_1d(site[f] % width, wx), ny = weights_1d(site[f] / width, wy);
    for (int i = 0; i < nx; ++i)
      for (int j = 0; j < ny; ++j)
        triplets.emplace_back(
            static_cast<int>(f),
            coarse_index[static_cast<std::size_t>(wy[j].coarse) * coarse_width + wx[i].coarse],
            wx[i].w * wy[j].w);
  }
  MultigridPreconditioner::Matrix p(static_cast<Eigen::Index>(site.size()),
                                    static_cast<Eigen::Index>(coarse_site.size()));
  p.setFromTriplets(triplets.begin(), triplets.end());
  return p;
}

// P^T A P by Gustavson's row-by-row product with a dense accumulator: each coarse row I sums
// w_iI a_ij w_jJ over the fine rows i that interpolate from I. About four times faster than
// Eigen's two general sparse products here, and allocation-free per row.
MultigridPreconditioner::Matrix galerkin(const MultigridPreconditioner::Matrix& a,
                                         const MultigridPreconditioner::Matrix& p,
                                         const MultigridPreconditioner::Matrix& pt) {
  const int nc = static_cast<int>(p.cols());
  std::vector<double> acc(static_cast<std::size_t>(nc), 0.0);
  std::vector<int> mark(static_cast<std::size_t>(nc), -1), touched;
  std::vector<int> outer(static_cast<std::size_t>(nc) + 1, 0), inner;
  std::vector<double> values;
  inner.reserve(static_cast<std::size_t>(nc) * 9);
  values.reserve(static_cast<std::size_t>(nc) * 9);
  for (int row = 0; row < nc; ++row) {
    touched.clear();
    for (int e = pt.outerIndexPtr()[row]; e < pt.outerIndexPtr()[row + 1]; ++e) {
      const int i = pt.innerIndexPtr()[e];
      const double wi = pt.valuePtr()[e];
      for (int f = a.outerIndexPtr()[i]; f < a.outerIndexPtr()[i + 1]; ++f) {
        const int j = a.innerIndexPtr()[f];
        const double v = wi * a.valuePtr()[f];
        for (int g = p.outerIndexPtr()[j]; g < p.outerIndexPtr()[j + 1]; ++g) {
          const int col = p.innerIndexPtr()[g];
          if (mark[col] != row) {
            mark[col] = row;
            acc[col] = 0;
            touched.push_back(col);
          }
          acc[col] += v * p.valuePtr()[g];
        }
      }
    }
    std::sort(touched.begin(), touched.end());
    for (int col : touched) {
      inner.push_back(col);
      values.push_back(acc[col]);
    }
    outer[row + 1] = static_cast<int>(inner.size());
  }
  MultigridPreconditioner::Matrix out(nc, nc);
  out.resizeNonZeros(static_cast<Eigen::Index>(inner.size()));
  std::copy(outer.begin(), outer.end(), out.outerIndexPtr());
  std::copy(inner.begin(), inner.end(), out.innerIndexPtr());
  std::copy(values.begin(), values.end(), out.valuePtr());
  return out;
}

Eigen::VectorXd inverse_diagonal(const MultigridPreconditioner::Matrix& a) {
  Eigen::VectorXd d = a.diagonal();
  for (Eigen::Index i = 0; i < d.size(); ++i) d[i] = d[i] > 0 ? 1.0 / d[i] : 0.0;
  return d;
}

// One Gauss-Seidel sweep on a x = b, forward or backward.
void gauss_seidel(const MultigridPreconditioner::Matrix& a, const Eigen::VectorXd& inv_diag,
                  const Eigen::VectorXd& b, Eigen::VectorXd& x, bool forward) {
  const Eigen::Index n = a.rows();
  const int* outer = a.outerIndexPtr();
  const int* inner = a.innerIndexPtr();
  const double* value = a.valuePtr();
  for (Eigen::Index k = 0; k < n; ++k) {
    const Eigen::Index i = forward ? k : n - 1 - k;
    double s = b[i];
    for (int e = outer[i]; e < outer[i + 1]; ++e)
      if (inner[e] != i) s -= value[e] * x[inner[e]];
    x[i] = s * inv_diag[i];
  }
}

}  // namespace

struct MultigridPreconditioner::Impl {
  std::vector<Level> levels;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> coarsest;

  void cycle(std::size_t l, const Eigen::VectorXd& b, Eigen::VectorXd& x) const {
    if (l + 1 == levels.size()) {
      x = coarsest.solve(b);
      return;
    }
    const Level& level = levels[l];
    x.setZero(b.size());
    gauss_seidel(level.a, level.inverse_diagonal, b, x, true);
    const Eigen::VectorXd residual = b - level.a * x;
    const Eigen::VectorXd coarse_b = level.restriction * residual;
    Eigen::VectorXd coarse_x;
    cycle(l + 1, coarse_b, coarse_x);
    x += level.prolong * coarse_x;
    gauss_seidel(level.a, level.inverse_diagonal, b, x, false);
  }
};

MultigridPreconditioner::MultigridPreconditioner(Matrix a, const std::vector<int>& site, int width,
                                                 int height)
    : impl_(std::make_unique<Impl>()) {
  std::vector<int> current_site = site;
  int w = width, h = height;
  // Levels hold Eigen sparse matrices, whose moves are not noexcept: growing the vector would
  // copy every level.
  impl_->levels.reserve(kMaxLevels);
  impl_->levels.emplace_back();
  impl_->levels.back().a = std::move(a);
  while (impl_->levels.back().a.rows() > kCoarsest &&
         static_cast<int>(impl_->levels.size()) < kMaxLevels) {
    Level& fine = impl_->levels.back();
    std::vector<int> coarse_site;
    int cw = 0, ch = 0;
    fine.prolong = interpolation(current_site, w, h, coarse_site, cw, ch);
    fine.restriction = fine.prolong.transpose();
    if (fine.prolong.cols() * 10 > fine.a.rows() * 9) break;  // no longer coarsening
    Matrix coarse = galerkin(fine.a, fine.prolong, fine.restriction);
    fine.inverse_diagonal = inverse_diagonal(fine.a);
    impl_->levels.emplace_back();
    impl_->levels.back().a = std::move(coarse);
    current_site = std::move(coarse_site);
    w = cw;
    h = ch;
  }
  Level& last = impl_->levels.back();
  last.prolong.resize(0, 0);
  last.restriction.resize(0, 0);
  Eigen::SparseMatrix<double> coarse = last.a;
  // A singular coarsest matrix (nothing held fixed, beta = 0: constants are a null vector) is
  // made definite by adding e0 e0^T; the caller projects the constants out afterwards.
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(coarse.rows());
  if ((coarse * ones).norm() < 1e-9 * coarse.diagonal().norm())
    coarse.coeffRef(0, 0) += coarse.coeff(0, 0) > 0 ? coarse.coeff(0, 0) : 1.0;
  impl_->coarsest.compute(coarse);
  if (impl_->coarsest.info() != Eigen::Success) {
    // P^T A P is singular when P is rank-deficient: a free vertex alone on an odd site (an
    // isolated pixel of the object, as in thin parts of a 256 px render) interpolates from
    // coarse nodes that nothing else touches, giving them identical columns. Their difference is
    // in P's null space, which the coarse correction P x_c never sees, so a small diagonal shift
    // makes the level definite without changing the correction in range(P^T).
    for (Eigen::Index i = 0; i < coarse.rows(); ++i)
      coarse.coeffRef(i, i) += 1e-6 * std::max(coarse.coeff(i, i), 1e-300);
    impl_->coarsest.compute(coarse);
  }
  if (impl_->coarsest.info() != Eigen::Success)
    throw SolverError("multigrid: the coarsest level could not be factorised");
}

MultigridPreconditioner::~MultigridPreconditioner() = default;

int MultigridPreconditioner::levels() const { return static_cast<int>(impl_->levels.size()); }

void MultigridPreconditioner::apply(const Eigen::VectorXd& r, Eigen::VectorXd& z) const {
  impl_->cycle(0, r, z);
}

}  // namespace basrelief::detail
