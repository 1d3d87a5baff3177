#include "reconstruct/multigrid.h"

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <bit>
#include <cstdint>

#include "basrelief/types.h"

namespace basrelief::detail {

void multiply(const CsrRows& a, const double* x, double* y) {
  with_values(a, [&](auto values) {
#pragma omp parallel for schedule(static) if (a.rows >= kParallelMin)
    for (int i = 0; i < a.rows; ++i) {
      double s = 0;
      for (int k = a.start[i]; k < a.start[i + 1]; ++k) s += values[k] * x[a.columns[k]];
      y[i] = s;
    }
  });
}

namespace {

constexpr int kCoarsest = 2500;  // factorise below this many unknowns
constexpr int kMaxLevels = 24;
constexpr int kRowBlock = 4096;  // rows per task of the parallel Galerkin product

struct Level {
  CsrOwned owned;  // coarse levels; the finest is the caller's matrix
  CsrRows a;
  std::vector<double> inverse_diagonal;
  Interpolation prolong;      // fine x coarse
  Interpolation restriction;  // coarse x fine (the transpose)
  // Scratch of one V-cycle (apply is not thread-safe, as the DCT preconditioner's is not).
  mutable Eigen::VectorXd x, b, residual;
};

// Bilinear interpolation from the even sites of a width x height lattice to the unknowns at
// `site`. Returns P and fills the coarse unknowns' sites on the (width/2+1) x (height/2+1) lattice.
// Built straight into compressed rows (each row's at most four columns sorted), as a triplet list
// sorted afterwards would give, without the list.
Interpolation interpolation(const std::vector<int>& site, int width, int height,
                            std::vector<int>& coarse_site, int& coarse_width, int& coarse_height,
                            std::vector<int>& coarse_index) {
  const Divider by_width(width);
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
  coarse_index.assign(coarse_total, -1);
  for (int s : site) {
    Weight wx[2], wy[2];
    const int y = by_width(s);
    const int nx = weights_1d(s - y * width, wx), ny = weights_1d(y, wy);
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
  Interpolation p;
  p.rows = static_cast<int>(site.size());
  p.cols = static_cast<int>(coarse_site.size());
  p.start.assign(site.size() + 1, 0);
  for (std::size_t f = 0; f < site.size(); ++f) {
    const int y = by_width(site[f]), x = site[f] - y * width;
    p.start[f + 1] = p.start[f] + (x % 2 ? 2 : 1) * (y % 2 ? 2 : 1);
  }
  p.columns.resize(static_cast<std::size_t>(p.start.back()));
  p.values.resize(p.columns.size());
#pragma omp parallel for schedule(static) if (site.size() >= kParallelMin)
  for (std::size_t f = 0; f < site.size(); ++f) {
    Weight wx[2], wy[2];
    const int y = by_width(site[f]);
    const int nx = weights_1d(site[f] - y * width, wx), ny = weights_1d(y, wy);
    std::pair<int, double> entry[4];
    int m = 0;
    for (int i = 0; i < nx; ++i)
      for (int j = 0; j < ny; ++j)
        entry[m++] = {
            coarse_index[static_cast<std::size_t>(wy[j].coarse) * coarse_width + wx[i].coarse],
            wx[i].w * wy[j].w};
    for (int k = 1; k < m; ++k)  // insertion sort of at most four (std::sort warns here)
      for (int j = k; j > 0 && entry[j].first < entry[j - 1].first; --j)
        std::swap(entry[j], entry[j - 1]);
    for (int k = 0; k < m; ++k) {
      p.columns[static_cast<std::size_t>(p.start[f] + k)] = entry[k].first;
      p.values[static_cast<std::size_t>(p.start[f] + k)] = static_cast<float>(entry[k].second);
    }
  }
  return p;
}

Interpolation transpose(const Interpolation& a) {
  Interpolation t;
  t.rows = a.cols;
  t.cols = a.rows;
  t.start.assign(static_cast<std::size_t>(a.cols) + 1, 0);
  for (int c : a.columns) ++t.start[static_cast<std::size_t>(c) + 1];
  for (int i = 0; i < a.cols; ++i) t.start[i + 1] += t.start[i];
  t.columns.resize(a.columns.size());
  t.values.resize(a.values.size());
  std::vector<int> fill(t.start.begin(), t.start.end() - 1);
  for (int i = 0; i < a.rows; ++i)
    for (int k = a.start[i]; k < a.start[i + 1]; ++k) {
      const int at = fill[a.columns[k]]++;
      t.columns[at] = i;
      t.values[at] = a.values[k];
    }
  return t;
}

// Rows equal to a reference row up to a translation on the lattice: as many entries, in columns
// at the same site offsets, with the same values bit for bit. The reference is the first of the
// longest rows (on the pixel grid, an inner pixel whose six neighbours are free).
std::vector<std::uint8_t> standard_rows(const CsrRows& a, const std::vector<int>& site) {
  std::vector<std::uint8_t> standard(static_cast<std::size_t>(a.rows), 0);
  int ref = 0;
  for (int i = 1; i < a.rows; ++i)
    if (a.start[i + 1] - a.start[i] > a.start[ref + 1] - a.start[ref]) ref = i;
  const int size = a.rows ? a.start[ref + 1] - a.start[ref] : 0;
  if (size == 0) return standard;
  std::vector<int> offset(static_cast<std::size_t>(size));
  std::vector<std::uint64_t> bits(static_cast<std::size_t>(size));
  for (int e = 0; e < size; ++e) {
    offset[e] = site[a.columns[a.start[ref] + e]] - site[ref];
    bits[e] = std::bit_cast<std::uint64_t>(a.value(a.start[ref] + e));
  }
#pragma omp parallel for schedule(static) if (a.rows >= kParallelMin)
  for (int i = 0; i < a.rows; ++i) {
    if (a.start[i + 1] - a.start[i] != size) continue;
    bool same = true;
    for (int e = 0; e < size && same; ++e) {
      const int k = a.start[i] + e;
      same = site[a.columns[k]] - site[i] == offset[e] &&
             std::bit_cast<std::uint64_t>(a.value(k)) == bits[e];
    }
    standard[i] = same ? 1 : 0;
  }
  return standard;
}

// P^T A P by Gustavson's row-by-row product with a dense accumulator: each coarse row I sums
// w_iI a_ij w_jJ over the fine rows i that interpolate from I. Blocks of rows run in parallel,
// each into its own arrays, concatenated in order: a row's sums do not depend on the partition.
//
// Most coarse rows repeat one computation: when the nine fine rows around 2I (the whole of P^T's
// row I) are all standard rows (standard_rows), the same weights meet the same values in the
// same order, so row I is the first such row's, moved on the lattice: its values are copied and
// its columns looked up in coarse_index. Those coarse rows are the coarse level's standard rows
// (`coarse_standard`). The product was 564M of 2.8G instructions at 1024 px (callgrind), 20% of
// the run, with 15.8M multiply-adds in its inner loop.
CsrOwned galerkin(const CsrRows& a, const Interpolation& p, const Interpolation& pt,
                  const std::vector<std::uint8_t>& fine_standard,
                  const std::vector<int>& coarse_site, const std::vector<int>& coarse_index,
                  std::vector<std::uint8_t>& coarse_standard) {
  const int nc = p.cols;
  const int blocks = (nc + kRowBlock - 1) / kRowBlock;
  std::vector<std::vector<int>> block_columns(static_cast<std::size_t>(blocks));
  std::vector<std::vector<double>> block_values(static_cast<std::size_t>(blocks));
  CsrOwned out;
  out.rows = out.cols = nc;
  out.start.assign(static_cast<std::size_t>(nc) + 1, 0);
  coarse_standard.assign(static_cast<std::size_t>(nc), 0);
  auto is_standard = [&](int row) {
    if (pt.start[row + 1] - pt.start[row] != 9) return false;
    for (int e = pt.start[row]; e < pt.start[row + 1]; ++e)
      if (!fine_standard[pt.columns[e]]) return false;
    return true;
  };
  // Row `row` the general way, appended; its size.
  auto general_row = [&](int row, std::vector<double>& acc, std::vector<int>& mark,
                         std::vector<int>& touched, std::vector<int>& inner,
                         std::vector<double>& values) {
    if (acc.empty()) {
      acc.assign(static_cast<std::size_t>(nc), 0.0);
      mark.assign(static_cast<std::size_t>(nc), -1);
    }
    touched.clear();
    for (int e = pt.start[row]; e < pt.start[row + 1]; ++e) {
      const int i = pt.columns[e];
      const double wi = pt.values[e];
      for (int f = a.start[i]; f < a.start[i + 1]; ++f) {
        const int j = a.columns[f];
        const double v = wi * a.value(f);
        for (int g = p.start[j]; g < p.start[j + 1]; ++g) {
          const int col = p.columns[g];
          if (mark[col] != row) {
            mark[col] = row;
            acc[col] = 0;
            touched.push_back(col);
          }
          acc[col] += v * p.values[g];
        }
      }
    }
    std::sort(touched.begin(), touched.end());
    for (int col : touched) {
      inner.push_back(col);
      values.push_back(acc[col]);
    }
    return static_cast<int>(touched.size());
  };
  // The standard coarse row: site offsets of its columns and its values.
  std::vector<int> standard_offset;
  std::vector<double> standard_value;
  for (int row = 0; row < nc; ++row)
    if (is_standard(row)) {
      std::vector<double> acc;
      std::vector<int> mark, touched, inner;
      general_row(row, acc, mark, touched, inner, standard_value);
      for (int col : inner) standard_offset.push_back(coarse_site[col] - coarse_site[row]);
      break;
    }
  const bool memo = !standard_offset.empty();
  const std::size_t lattice = coarse_index.size();
  // Parallel by the work (the fine nonzeros), not the coarse rows: the second level's product
  // (21.7k coarse rows at 1024 px, under kParallelMin) took 16 ms on one thread.
  const bool parallel = blocks > 1 && a.start[a.rows] >= 4 * kParallelMin;
  // Each block's room is made here, by the calling thread: made by the worker that runs the block
  // (which depends on timing), it came from that worker's arena or from the main heap, and the
  // holes left after the copy below differed from run to run (the 4096 px full grid peaked at
  // 1.57-1.90 GB on two threads, 1.56 GB on one).
  for (int block = 0; block < blocks; ++block) {
    const int rows = std::min(nc, (block + 1) * kRowBlock) - block * kRowBlock;
    block_columns[block].reserve(static_cast<std::size_t>(rows) * 9);
    block_values[block].reserve(static_cast<std::size_t>(rows) * 9);
  }
#pragma omp parallel if (parallel)
  {
    std::vector<double> acc;  // made when first needed
    std::vector<int> mark, touched;
#pragma omp for schedule(dynamic, 1)
    for (int block = 0; block < blocks; ++block) {
      std::vector<int>& inner = block_columns[block];
      std::vector<double>& values = block_values[block];
      const int first = block * kRowBlock, last = std::min(nc, first + kRowBlock);
      for (int row = first; row < last; ++row) {
        if (memo && is_standard(row)) {
          const std::size_t at = inner.size();
          bool found = true;
          for (std::size_t k = 0; k < standard_offset.size() && found; ++k) {
            const long long s = static_cast<long long>(coarse_site[row]) + standard_offset[k];
            found = s >= 0 && static_cast<std::size_t>(s) < lattice &&
                    coarse_index[static_cast<std::size_t>(s)] >= 0;
            if (found) inner.push_back(coarse_index[static_cast<std::size_t>(s)]);
          }
          if (found) {
            values.insert(values.end(), standard_value.begin(), standard_value.end());
            out.start[row + 1] = static_cast<int>(standard_offset.size());
            coarse_standard[static_cast<std::size_t>(row)] = 1;
            continue;
          }
          inner.resize(at);  // cannot happen on a lattice; summed the general way
        }
        out.start[row + 1] = general_row(row, acc, mark, touched, inner, values);
      }
    }
  }
  for (int i = 0; i < nc; ++i) out.start[i + 1] += out.start[i];
  out.columns.resize(static_cast<std::size_t>(out.start[nc]));
  out.values.resize(out.columns.size());
#pragma omp parallel for schedule(static) if (nc >= kParallelMin)
  for (int block = 0; block < blocks; ++block) {
    const std::size_t at = static_cast<std::size_t>(out.start[block * kRowBlock]);
    std::copy(block_columns[block].begin(), block_columns[block].end(), out.columns.begin() + at);
    std::copy(block_values[block].begin(), block_values[block].end(), out.values.begin() + at);
  }
  return out;
}

std::vector<double> inverse_diagonal(const CsrRows& a) {
  std::vector<double> d(static_cast<std::size_t>(a.rows), 0.0);
#pragma omp parallel for schedule(static) if (a.rows >= kParallelMin)
  for (int i = 0; i < a.rows; ++i) {
    const int* first = a.columns + a.start[i];
    const int* last = a.columns + a.start[i + 1];
    const int* at = std::lower_bound(first, last, i);
    const double diagonal = at != last && *at == i ? a.value(at - a.columns) : 0.0;
    d[i] = diagonal > 0 ? 1.0 / diagonal : 0.0;
  }
  return d;
}

// One Gauss-Seidel sweep on a x = b, forward or backward. Sequential by nature: the smoother's
// order is what makes the V-cycle symmetric, and a coloured one would change every result.
template <class Values>
void gauss_seidel(const CsrRows& a, Values values, const std::vector<double>& inv_diag,
                  const Eigen::VectorXd& b, Eigen::VectorXd& x, bool forward) {
  const int n = a.rows;
  for (int k = 0; k < n; ++k) {
    const int i = forward ? k : n - 1 - k;
    double s = b[i];
    const int first = a.start[i], size = a.start[i + 1] - first;
    const int* c = a.columns + first;
    const auto v = [&](int e) { return values[first + e]; };
    // The lattice's full rows (7 entries on the finest level, 9 on the coarser ones) with the
    // diagonal in the middle, unrolled: the same subtractions in the same order, without the
    // loop's test of every column (a tenth of the sweeps' time at 1024 px, perf).
    if (size == 7 && c[3] == i) {
      s -= v(0) * x[c[0]];
      s -= v(1) * x[c[1]];
      s -= v(2) * x[c[2]];
      s -= v(4) * x[c[4]];
      s -= v(5) * x[c[5]];
      s -= v(6) * x[c[6]];
    } else if (size == 9 && c[4] == i) {
      s -= v(0) * x[c[0]];
      s -= v(1) * x[c[1]];
      s -= v(2) * x[c[2]];
      s -= v(3) * x[c[3]];
      s -= v(5) * x[c[5]];
      s -= v(6) * x[c[6]];
      s -= v(7) * x[c[7]];
      s -= v(8) * x[c[8]];
    } else {
      for (int e = 0; e < size; ++e)
        if (c[e] != i) s -= v(e) * x[c[e]];
    }
    x[i] = s * inv_diag[i];
  }
}
void gauss_seidel(const CsrRows& a, const std::vector<double>& inv_diag, const Eigen::VectorXd& b,
                  Eigen::VectorXd& x, bool forward) {
  with_values(a, [&](auto values) { gauss_seidel(a, values, inv_diag, b, x, forward); });
}

// The forward sweep from x = 0: the columns after i still hold 0, and subtracting a_ij * 0
// leaves s as it is (but for the sign of a zero s, which no non-zero result depends on), so each
// row stops at its diagonal. Half the terms of a V-cycle's first sweep, and x needs no zeroing.
template <class Values>
void gauss_seidel_from_zero(const CsrRows& a, Values values, const std::vector<double>& inv_diag,
                            const Eigen::VectorXd& b, Eigen::VectorXd& x) {
  const int n = a.rows;
  x.resize(n);
  for (int i = 0; i < n; ++i) {
    double s = b[i];
    const int first = a.start[i], size = a.start[i + 1] - first;
    const int* c = a.columns + first;
    const auto v = [&](int e) { return values[first + e]; };
    if (size == 7 && c[3] == i) {
      s -= v(0) * x[c[0]];
      s -= v(1) * x[c[1]];
      s -= v(2) * x[c[2]];
    } else if (size == 9 && c[4] == i) {
      s -= v(0) * x[c[0]];
      s -= v(1) * x[c[1]];
      s -= v(2) * x[c[2]];
      s -= v(3) * x[c[3]];
    } else {
      for (int e = 0; e < size && c[e] < i; ++e) s -= v(e) * x[c[e]];
    }
    x[i] = s * inv_diag[i];
  }
}
void gauss_seidel_from_zero(const CsrRows& a, const std::vector<double>& inv_diag,
                            const Eigen::VectorXd& b, Eigen::VectorXd& x) {
  with_values(a, [&](auto values) { gauss_seidel_from_zero(a, values, inv_diag, b, x); });
}

Eigen::SparseMatrix<double> to_eigen(const CsrRows& a) {
  Eigen::SparseMatrix<double, Eigen::RowMajor, int> m(a.rows, a.cols);
  m.resizeNonZeros(a.start[a.rows]);
  std::copy(a.start, a.start + a.rows + 1, m.outerIndexPtr());
  std::copy(a.columns, a.columns + a.start[a.rows], m.innerIndexPtr());
  for (int k = 0; k < a.start[a.rows]; ++k) m.valuePtr()[k] = a.value(k);
  return m;
}

}  // namespace

struct MultigridPreconditioner::Impl {
  std::vector<Level> levels;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> coarsest;

  // Solves level l for b into x (the finest level's are the caller's, no copies; the coarser
  // ones each level's scratch).
  void cycle(std::size_t l, const Eigen::VectorXd& rhs, Eigen::VectorXd& solution) const {
    const Level& level = levels[l];
    if (l + 1 == levels.size()) {
      solution = coarsest.solve(rhs);
      return;
    }
    const Level& coarse = levels[l + 1];
    const int n = level.a.rows;
    gauss_seidel_from_zero(level.a, level.inverse_diagonal, rhs, solution);
    level.residual.resize(n);
    const double* b = rhs.data();
    const double* xs = solution.data();
    double* residual = level.residual.data();
    const CsrRows a = level.a;
    with_values(a, [&](auto values) {
#pragma omp parallel for schedule(static) if (n >= kParallelMin)
      for (int i = 0; i < n; ++i) {
        double s = 0;  // (A x)_i summed as multiply() sums it, then subtracted: b - A x
        for (int k = a.start[i]; k < a.start[i + 1]; ++k) s += values[k] * xs[a.columns[k]];
        residual[i] = b[i] - s;
      }
    });
    coarse.b.resize(coarse.a.rows);
    const Interpolation& pt = level.restriction;
    double* coarse_b = coarse.b.data();
#pragma omp parallel for schedule(static) if (pt.rows >= kParallelMin)
    for (int i = 0; i < pt.rows; ++i) {
      double s = 0;
      for (int k = pt.start[i]; k < pt.start[i + 1]; ++k)
        s += pt.values[k] * residual[pt.columns[k]];
      coarse_b[i] = s;
    }
    cycle(l + 1, coarse.b, coarse.x);
    const Interpolation& p = level.prolong;
    const double* coarse_x = coarse.x.data();
    double* x = solution.data();
#pragma omp parallel for schedule(static) if (n >= kParallelMin)
    for (int i = 0; i < n; ++i) {
      double s = 0;
      for (int k = p.start[i]; k < p.start[i + 1]; ++k) s += p.values[k] * coarse_x[p.columns[k]];
      x[i] += s;
    }
    gauss_seidel(level.a, level.inverse_diagonal, rhs, solution, false);
  }
};

MultigridPreconditioner::MultigridPreconditioner(const CsrRows& a, const std::vector<int>& site,
                                                 int width, int height)
    : impl_(std::make_unique<Impl>()) {
  std::vector<int> current_site = site;
  std::vector<std::uint8_t> standard;  // the current level's standard rows (galerkin)
  int w = width, h = height;
  // Levels are referred to by their views: growing the vector must not move them.
  impl_->levels.reserve(kMaxLevels);
  impl_->levels.emplace_back();
  impl_->levels.back().a = a;
  while (impl_->levels.back().a.rows > kCoarsest &&
         static_cast<int>(impl_->levels.size()) < kMaxLevels) {
    Level& fine = impl_->levels.back();
    std::vector<int> coarse_site;
    int cw = 0, ch = 0;
    std::vector<int> coarse_index;
    fine.prolong = interpolation(current_site, w, h, coarse_site, cw, ch, coarse_index);
    if (static_cast<long>(fine.prolong.cols) * 10 > static_cast<long>(fine.a.rows) * 9) {
      fine.prolong = {};
      break;  // no longer coarsening
    }
    fine.restriction = transpose(fine.prolong);
    if (standard.empty()) standard = standard_rows(fine.a, current_site);
    std::vector<std::uint8_t> coarse_standard;
    CsrOwned coarse = galerkin(fine.a, fine.prolong, fine.restriction, standard, coarse_site,
                               coarse_index, coarse_standard);
    standard = std::move(coarse_standard);
    fine.inverse_diagonal = inverse_diagonal(fine.a);
    impl_->levels.emplace_back();
    impl_->levels.back().owned = std::move(coarse);
    impl_->levels.back().a = view(impl_->levels.back().owned);
    current_site = std::move(coarse_site);
    w = cw;
    h = ch;
  }
  Eigen::SparseMatrix<double> coarse = to_eigen(impl_->levels.back().a);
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

CsrRows MultigridPreconditioner::matrix(int level) const {
  return impl_->levels.at(static_cast<std::size_t>(level)).a;
}

const Interpolation& MultigridPreconditioner::prolongation(int level) const {
  return impl_->levels.at(static_cast<std::size_t>(level)).prolong;
}

void MultigridPreconditioner::apply(const Eigen::VectorXd& r, Eigen::VectorXd& z) const {
  impl_->cycle(0, r, z);
}

}  // namespace basrelief::detail
