#include "reconstruct/aggregation_amg.h"

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <cstdint>

#include "basrelief/types.h"

namespace basrelief::detail {

namespace {

constexpr int kCoarsest = 2000;  // factorise below this many unknowns
constexpr int kMaxLevels = 30;
constexpr double kStrength = 0.08;  // the usual threshold of smoothed aggregation in 2D
constexpr int kRowBlock = 4096;     // rows per task: fixed, so results do not depend on threads
// Threads only pay on large levels: a fork and join costs more than a small product, and far
// more when the cores are shared (measured: 31% of a 1024 px run in libgomp's waits). Loops are
// scheduled dynamically in blocks: on a shared machine a thread that is not running holds up
// the others by one block, not by half the work.
constexpr int kParallelRows = 100000;

// A dense accumulator over `cols` columns that remembers which it touched.
struct Accumulator {
  explicit Accumulator(int cols)
      : sum(static_cast<std::size_t>(cols), 0.0), mark(static_cast<std::size_t>(cols), 0) {}
  std::vector<double> sum;
  std::vector<std::uint8_t> mark;
  std::vector<int> touched;
  void add(int col, double v) {
    if (!mark[col]) {
      mark[col] = 1;
      sum[col] = 0;
      touched.push_back(col);
    }
    sum[col] += v;
  }
  void clear() {
    for (int c : touched) mark[c] = 0;
    touched.clear();
  }
};

// Builds a matrix row by row in parallel: `row(i, acc)` adds row i's entries into `acc`. Each row
// is computed by one thread alone, so the values do not depend on the number of threads. Rows are
// computed twice, once to count their entries and once to write them in place: buffering them
// per block held the product twice at once (100 MB more at 4096 px, the set-up's peak).
template <class RowFn>
CsrMatrix build_rows(int rows, int cols, RowFn row) {
  const int blocks = (rows + kRowBlock - 1) / kRowBlock;
  CsrMatrix m;
  m.rows = rows;
  m.cols = cols;
  m.start.assign(static_cast<std::size_t>(rows) + 1, 0);
#pragma omp parallel if (rows >= kParallelRows)
  {
    Accumulator acc(cols);
#pragma omp for schedule(dynamic, 1)
    for (int b = 0; b < blocks; ++b)
      for (int i = b * kRowBlock; i < std::min(rows, (b + 1) * kRowBlock); ++i) {
        row(i, acc);
        m.start[static_cast<std::size_t>(i) + 1] = static_cast<int>(acc.touched.size());
        acc.clear();
      }
      // The calling thread allocates the rows (master, not single; the loop above ends in a
      // barrier): glibc gives each thread a heap arena of its own, and a worker's does not reuse
      // what the caller's heap holds free.
#pragma omp master
    {
      for (int i = 0; i < rows; ++i) m.start[i + 1] += m.start[i];
      m.column.resize(static_cast<std::size_t>(m.start[rows]));
      m.value.resize(m.column.size());
    }
#pragma omp barrier
#pragma omp for schedule(dynamic, 1)
    for (int b = 0; b < blocks; ++b)
      for (int i = b * kRowBlock; i < std::min(rows, (b + 1) * kRowBlock); ++i) {
        row(i, acc);
        std::sort(acc.touched.begin(), acc.touched.end());
        int at = m.start[i];
        for (int c : acc.touched) {
          m.column[at] = c;
          m.value[at++] = acc.sum[c];
        }
        acc.clear();
      }
  }
  return m;
}

CsrMatrix transpose(const CsrView& a) {
  CsrMatrix t;
  t.rows = a.cols;
  t.cols = a.rows;
  t.start.assign(static_cast<std::size_t>(t.rows) + 1, 0);
  for (std::size_t k = 0; k < a.nonzeros(); ++k) ++t.start[a.column[k] + 1];
  for (int i = 0; i < t.rows; ++i) t.start[i + 1] += t.start[i];
  t.column.resize(a.nonzeros());
  t.value.resize(a.nonzeros());
  std::vector<int> fill(t.start.begin(), t.start.end() - 1);
  for (int i = 0; i < a.rows; ++i)
    for (int k = a.start[i]; k < a.start[i + 1]; ++k) {
      const int at = fill[a.column[k]]++;
      t.column[at] = i;  // rows visited in order: columns of t come out sorted
      t.value[at] = a.value[k];
    }
  return t;
}

// y = a x, parallel over rows (each row's sum in a fixed order).
void multiply(const CsrView& a, const Eigen::VectorXd& x, Eigen::VectorXd& y) {
  y.resize(a.rows);
#pragma omp parallel for schedule(dynamic, kRowBlock) if (a.rows >= kParallelRows)
  for (int i = 0; i < a.rows; ++i) {
    double s = 0;
    for (int k = a.start[i]; k < a.start[i + 1]; ++k) s += a.value[k] * x[a.column[k]];
    y[i] = s;
  }
}

// y += a x, parallel over rows.
void add_product(const CsrView& a, const Eigen::VectorXd& x, Eigen::VectorXd& y) {
#pragma omp parallel for schedule(dynamic, kRowBlock) if (a.rows >= kParallelRows)
  for (int i = 0; i < a.rows; ++i) {
    double s = 0;
    for (int k = a.start[i]; k < a.start[i + 1]; ++k) s += a.value[k] * x[a.column[k]];
    y[i] += s;
  }
}

// y = p^T x, scattered over p's rows in order (one thread: the sums' order is fixed). Storing
// p^T instead would cost 12 bytes per nonzero of p (60 MB at 4096 px) for a product this cheap.
void restrict_residual(const CsrView& p, const Eigen::VectorXd& x, Eigen::VectorXd& y) {
  y.setZero(p.cols);
  for (int i = 0; i < p.rows; ++i)
    for (int k = p.start[i]; k < p.start[i + 1]; ++k) y[p.column[k]] += p.value[k] * x[i];
}

std::vector<double> diagonal(const CsrView& a) {
  std::vector<double> d(static_cast<std::size_t>(a.rows), 0.0);
  for (int i = 0; i < a.rows; ++i)
    for (int k = a.start[i]; k < a.start[i + 1]; ++k)
      if (a.column[k] == i) d[i] = a.value[k];
  return d;
}

constexpr int kIsolated = -2;

// Aggregate of each row, and the number of aggregates. Greedy in index order (deterministic).
// Rows without strong connections (where the pull toward delta dominates: large background
// facets, coarse levels) stay out of the coarse space: Gauss-Seidel alone solves them well, and
// as singleton aggregates they would stop the coarsening.
std::vector<int> aggregate(const CsrView& a, const std::vector<double>& d, int& count) {
  const int n = a.rows;
  auto strong = [&](int i, int k) {
    const int j = a.column[k];
    return j != i && std::abs(a.value[k]) > kStrength * std::sqrt(std::abs(d[i] * d[j]));
  };
  std::vector<int> agg(static_cast<std::size_t>(n), -1);
  count = 0;
  // Pass 1: a root whose strong neighbours are all free takes them.
  for (int i = 0; i < n; ++i) {
    if (agg[i] != -1) continue;
    bool free = true, connected = false;
    for (int k = a.start[i]; k < a.start[i + 1] && free; ++k)
      if (strong(i, k)) {
        connected = true;
        if (agg[a.column[k]] >= 0) free = false;
      }
    if (!connected) {
      agg[i] = kIsolated;
      continue;
    }
    if (!free) continue;
    agg[i] = count;
    for (int k = a.start[i]; k < a.start[i + 1]; ++k)
      if (strong(i, k)) agg[a.column[k]] = count;
    ++count;
  }
  // Pass 2: the rest join the aggregate of their strongest aggregated neighbour (from pass 1).
  const std::vector<int> first = agg;
  for (int i = 0; i < n; ++i) {
    if (first[i] != -1) continue;
    double best = 0;
    for (int k = a.start[i]; k < a.start[i + 1]; ++k)
      if (strong(i, k) && first[a.column[k]] >= 0 && std::abs(a.value[k]) > best) {
        best = std::abs(a.value[k]);
        agg[i] = first[a.column[k]];
      }
  }
  // Pass 3: whatever is left (no strong neighbour aggregated) starts its own.
  for (int i = 0; i < n; ++i) {
    if (agg[i] != -1) continue;
    agg[i] = count;
    for (int k = a.start[i]; k < a.start[i + 1]; ++k)
      if (strong(i, k) && agg[a.column[k]] == -1) agg[a.column[k]] = count;
    ++count;
  }
  return agg;
}

// P = (I - omega D^-1 A) P_tent, P_tent(i, agg(i)) = 1, omega = 4 / (3 rho(D^-1 A)) with rho
// bounded by Gershgorin's circles.
CsrMatrix smoothed_interpolation(const CsrView& a, const std::vector<double>& d,
                                 const std::vector<int>& agg, int count) {
  double rho = 0;
  for (int i = 0; i < a.rows; ++i) {
    double s = 0;
    for (int k = a.start[i]; k < a.start[i + 1]; ++k) s += std::abs(a.value[k]);
    if (d[i] > 0) rho = std::max(rho, s / d[i]);
  }
  const double omega = rho > 0 ? 4.0 / (3.0 * rho) : 0.0;
  return build_rows(a.rows, count, [&](int i, Accumulator& acc) {
    if (agg[i] >= 0) acc.add(agg[i], 1.0);
    if (d[i] > 0)
      for (int k = a.start[i]; k < a.start[i + 1]; ++k)
        if (agg[a.column[k]] >= 0) acc.add(agg[a.column[k]], -omega * a.value[k] / d[i]);
  });
}

// R (A P): half the work of the triple product row by row, since P's rows are wide. A P whole
// was the set-up's largest array (12 bytes a pixel at 4096 px): each block of coarse rows computes
// instead the rows of A P that its rows of R read (fine rows near each other along the Z-order
// numbering, few of them computed by two blocks), once per pass, into a buffer of its own. Each
// row of A P and each sum over them is formed as the product of A and P row by row formed it, in
// the same order, so the coarse matrix is the same to the last bit.
CsrMatrix galerkin(const CsrView& r, const CsrView& a, const CsrView& p) {
  struct ApRows {
    std::vector<int> slot;     // fine row -> its row in this buffer, -1 if not computed
    std::vector<int> touched;  // the fine rows computed
    std::vector<int> start{0}, column;
    std::vector<double> value;
  };
  // The rows of A P that R's rows lo..hi - 1 read.
  auto prepare = [&](ApRows& ap, Accumulator& acc, int lo, int hi) {
    for (int f : ap.touched) ap.slot[f] = -1;
    ap.touched.clear();
    ap.start.assign(1, 0);
    ap.column.clear();
    ap.value.clear();
    for (int row = lo; row < hi; ++row)
      for (int e = r.start[row]; e < r.start[row + 1]; ++e) {
        const int i = r.column[e];
        if (ap.slot[i] >= 0) continue;
        ap.slot[i] = static_cast<int>(ap.touched.size());
        ap.touched.push_back(i);
        for (int g = a.start[i]; g < a.start[i + 1]; ++g) {
          const int j = a.column[g];
          const double v = a.value[g];
          for (int f = p.start[j]; f < p.start[j + 1]; ++f) acc.add(p.column[f], v * p.value[f]);
        }
        std::sort(acc.touched.begin(), acc.touched.end());
        for (int c : acc.touched) {
          ap.column.push_back(c);
          ap.value.push_back(acc.sum[c]);
        }
        ap.start.push_back(static_cast<int>(ap.column.size()));
        acc.clear();
      }
  };
  auto row = [&](const ApRows& ap, int i, Accumulator& acc) {
    for (int e = r.start[i]; e < r.start[i + 1]; ++e) {
      const int k = ap.slot[r.column[e]];
      const double v = r.value[e];
      for (int f = ap.start[k]; f < ap.start[k + 1]; ++f) acc.add(ap.column[f], v * ap.value[f]);
    }
  };
  const int rows = r.rows;
  const int blocks = (rows + kRowBlock - 1) / kRowBlock;
  CsrMatrix m;
  m.rows = rows;
  m.cols = p.cols;
  m.start.assign(static_cast<std::size_t>(rows) + 1, 0);
  // As build_rows: a count pass, then a pass writing the rows in place.
#pragma omp parallel if (a.rows >= kParallelRows)
  {
    Accumulator acc(p.cols);
    ApRows ap;
    ap.slot.assign(static_cast<std::size_t>(a.rows), -1);
#pragma omp for schedule(dynamic, 1)
    for (int b = 0; b < blocks; ++b) {
      const int lo = b * kRowBlock, hi = std::min(rows, (b + 1) * kRowBlock);
      prepare(ap, acc, lo, hi);
      for (int i = lo; i < hi; ++i) {
        row(ap, i, acc);
        m.start[static_cast<std::size_t>(i) + 1] = static_cast<int>(acc.touched.size());
        acc.clear();
      }
    }
    // The calling thread allocates the rows (master, not single; the loop above ends in a
    // barrier): glibc gives each thread a heap arena of its own, and a worker's does not reuse
    // what the caller's heap holds free.
#pragma omp master
    {
      for (int i = 0; i < rows; ++i) m.start[i + 1] += m.start[i];
      m.column.resize(static_cast<std::size_t>(m.start[rows]));
      m.value.resize(m.column.size());
    }
#pragma omp barrier
#pragma omp for schedule(dynamic, 1)
    for (int b = 0; b < blocks; ++b) {
      const int lo = b * kRowBlock, hi = std::min(rows, (b + 1) * kRowBlock);
      prepare(ap, acc, lo, hi);
      for (int i = lo; i < hi; ++i) {
        row(ap, i, acc);
        std::sort(acc.touched.begin(), acc.touched.end());
        int at = m.start[i];
        for (int c : acc.touched) {
          m.column[at] = c;
          m.value[at++] = acc.sum[c];
        }
        acc.clear();
      }
    }
  }
  return m;
}

// One Gauss-Seidel sweep on a x = b, forward or backward, inside fixed blocks of rows; across
// blocks the values from before the sweep are used (block Jacobi), so the blocks run in parallel
// and the result does not depend on the number of threads. The sites are numbered along a
// Z-order curve, so a block is a compact patch and few couplings cross blocks. The backward sweep
// is the forward one's adjoint: the V-cycle stays symmetric.
void gauss_seidel(const CsrView& a, const std::vector<double>& inv_diag, const Eigen::VectorXd& b,
                  Eigen::VectorXd& x, bool forward, Eigen::VectorXd& before) {
  const int n = a.rows;
  before = x;
  const int blocks = (n + kRowBlock - 1) / kRowBlock;
#pragma omp parallel for schedule(dynamic, 1) if (n >= kParallelRows)
  for (int blk = 0; blk < blocks; ++blk) {
    const int lo = blk * kRowBlock, hi = std::min(n, lo + kRowBlock);
    for (int k = lo; k < hi; ++k) {
      const int i = forward ? k : lo + hi - 1 - k;
      double s = b[i];
      for (int e = a.start[i]; e < a.start[i + 1]; ++e) {
        const int j = a.column[e];
        if (j == i) continue;
        s -= a.value[e] * (j >= lo && j < hi ? x[j] : before[j]);
      }
      x[i] = s * inv_diag[i];
    }
  }
}

struct Level {
  CsrView a;  // owned below, or the caller's on the finest level
  CsrMatrix owned;
  std::vector<double> inverse_diagonal;
  CsrMatrix prolong;  // fine x coarse; restriction is its transpose, applied without storing it
};

}  // namespace

struct AggregationAmg::Impl {
  std::vector<Level> levels;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> coarsest;

  void cycle(std::size_t l, const Eigen::VectorXd& b, Eigen::VectorXd& x) const {
    if (l + 1 == levels.size()) {
      x = coarsest.solve(b);
      return;
    }
    const Level& level = levels[l];
    x.setZero(b.size());
    // One work vector of this level's size: the smoother's copy, then the residual.
    Eigen::VectorXd work, coarse_b, coarse_x;
    gauss_seidel(level.a, level.inverse_diagonal, b, x, true, work);
    multiply(level.a, x, work);
    work = b - work;
    restrict_residual(level.prolong.view(), work, coarse_b);
    cycle(l + 1, coarse_b, coarse_x);
    add_product(level.prolong.view(), coarse_x, x);
    gauss_seidel(level.a, level.inverse_diagonal, b, x, false, work);
  }
};

AggregationAmg::AggregationAmg(CsrView a) : impl_(std::make_unique<Impl>()) {
  auto& levels = impl_->levels;
  levels.reserve(kMaxLevels);  // views into `owned` must not move
  levels.emplace_back();
  levels.back().a = a;
  while (levels.back().a.rows > kCoarsest && static_cast<int>(levels.size()) < kMaxLevels) {
    Level& fine = levels.back();
    const std::vector<double> d = diagonal(fine.a);
    int count = 0;
    const std::vector<int> agg = aggregate(fine.a, d, count);
    if (count == 0 || count * 10 > fine.a.rows * 9) break;  // no longer coarsening
    fine.prolong = smoothed_interpolation(fine.a, d, agg, count);
    const CsrMatrix restriction = transpose(fine.prolong.view());
    fine.inverse_diagonal.resize(d.size());
    for (std::size_t i = 0; i < d.size(); ++i)
      fine.inverse_diagonal[i] = d[i] > 0 ? 1.0 / d[i] : 0.0;
    CsrMatrix coarse = galerkin(restriction.view(), fine.a, fine.prolong.view());
    levels.emplace_back();
    levels.back().owned = std::move(coarse);
    levels.back().a = levels.back().owned.view();
  }
  const CsrView& last = levels.back().a;
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(last.nonzeros());
  for (int i = 0; i < last.rows; ++i)
    for (int k = last.start[i]; k < last.start[i + 1]; ++k)
      triplets.emplace_back(i, last.column[k], last.value[k]);
  Eigen::SparseMatrix<double> coarse(last.rows, last.cols);
  coarse.setFromTriplets(triplets.begin(), triplets.end());
  // A singular coarsest matrix (nothing held fixed, beta = 0: constants are a null vector) is
  // made definite by adding e0 e0^T; the caller projects the constants out afterwards.
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(coarse.rows());
  if ((coarse * ones).norm() < 1e-9 * coarse.diagonal().norm())
    coarse.coeffRef(0, 0) += coarse.coeff(0, 0) > 0 ? coarse.coeff(0, 0) : 1.0;
  impl_->coarsest.compute(coarse);
  if (impl_->coarsest.info() != Eigen::Success) {
    for (Eigen::Index i = 0; i < coarse.rows(); ++i)
      coarse.coeffRef(i, i) += 1e-6 * std::max(coarse.coeff(i, i), 1e-300);
    impl_->coarsest.compute(coarse);
  }
  if (impl_->coarsest.info() != Eigen::Success)
    throw SolverError("algebraic multigrid: the coarsest level could not be factorised");
}

AggregationAmg::~AggregationAmg() = default;

int AggregationAmg::levels() const { return static_cast<int>(impl_->levels.size()); }

double AggregationAmg::operator_complexity() const {
  double total = 0;
  for (const Level& l : impl_->levels) total += static_cast<double>(l.a.nonzeros());
  return total / static_cast<double>(std::max<std::size_t>(1, impl_->levels.front().a.nonzeros()));
}

void AggregationAmg::apply(const Eigen::VectorXd& r, Eigen::VectorXd& z) const {
  impl_->cycle(0, r, z);
}

}  // namespace basrelief::detail
