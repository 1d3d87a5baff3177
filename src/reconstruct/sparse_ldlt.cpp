#include "reconstruct/sparse_ldlt.h"

#include <amd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <new>
#include <string>
#include <system_error>
#include <thread>

#include "basrelief/types.h"

namespace basrelief::detail {

namespace {

// The parallel split is searched by opening up to this many nodes of the elimination tree from
// its roots (a heap operation each: cheap next to the factorisation). At 1024 px the best split
// opens about 1000 (the second thread's share 0.41; 0.37 when stopped at 400).
constexpr int kSplitSearchSteps = 4000;
// The split is used only when the smaller set takes at least this share of the work's estimate
// (the armadillo at 1024 px: 0.41); on chain-like trees a second thread would have little to do.
constexpr double kMinParallelShare = 0.2;
// Below this many rows a second thread's start (tens of microseconds, twice) is not worth it.
constexpr int kParallelAbove = 20000;

struct Split {
  std::vector<signed char> label;  // per row: 0 or 1, the thread of its subtree; 2: after both
  double parallel_share = 0;
};

// Greedy (largest first) assignment of subtrees of work w to two bins; returns the larger bin's
// work and, when `bin` is given, each subtree's bin.
double two_bins(const std::vector<int>& roots, const std::vector<double>& work,
                std::vector<int>* bin) {
  std::vector<int> order(roots.size());
  for (std::size_t r = 0; r < roots.size(); ++r) order[r] = static_cast<int>(r);
  std::sort(order.begin(), order.end(), [&](int x, int y) {
    return work[roots[x]] > work[roots[y]] || (work[roots[x]] == work[roots[y]] && x < y);
  });
  double load[2] = {0, 0};
  if (bin) bin->assign(roots.size(), 0);
  for (int r : order) {
    const int b = load[1] < load[0] ? 1 : 0;
    load[b] += work[roots[r]];
    if (bin) (*bin)[r] = b;
  }
  return std::max(load[0], load[1]);
}

// Two disjoint sets of subtrees of the elimination tree with about equal work, and the rows
// above them: opens the heaviest subtree one step at a time from the roots and keeps the step at
// which (work of the columns above) + (larger set) is least. `own_work`: each column's.
Split split_tree(const std::vector<int>& parent, const std::vector<double>& own_work) {
  const int n = static_cast<int>(parent.size());
  std::vector<double> work = own_work;  // of each subtree
  std::vector<int> child_head(n, -1), next_sibling(n, -1);
  std::vector<int> roots;
  for (int k = 0; k < n; ++k) {
    if (parent[k] >= 0) work[parent[k]] += work[k];  // the parent comes after its children
  }
  for (int k = n - 1; k >= 0; --k) {  // children lists in increasing order
    if (parent[k] >= 0) {
      next_sibling[k] = child_head[parent[k]];
      child_head[parent[k]] = k;
    } else {
      roots.push_back(k);
    }
  }
  double total = 0;
  for (int r : roots) total += work[r];

  // The open subtrees (those that may go to a thread) in a heap by work, heaviest on top. The
  // larger set's work is estimated while searching as max(half the open work, the heaviest
  // subtree), which the largest-first assignment made at the end comes close to.
  auto lighter = [&](int x, int y) { return work[x] < work[y] || (work[x] == work[y] && x > y); };
  std::vector<int> open = roots;
  std::make_heap(open.begin(), open.end(), lighter);
  std::vector<int> above;  // rows opened: after both threads
  double above_work = 0, open_work = total;
  auto estimate = [&] { return above_work + std::max(open_work / 2, work[open.front()]); };
  double best = estimate();
  std::size_t best_above = 0;
  for (int step = 0; step < kSplitSearchSteps && !open.empty(); ++step) {
    std::pop_heap(open.begin(), open.end(), lighter);
    const int node = open.back();
    open.pop_back();
    above.push_back(node);
    above_work += own_work[node];
    open_work -= work[node];
    for (int c = child_head[node]; c >= 0; c = next_sibling[c]) {
      open.push_back(c);
      std::push_heap(open.begin(), open.end(), lighter);
      open_work += work[c];
    }
    if (open.empty()) break;
    const double cost = estimate();
    if (cost < best) {
      best = cost;
      best_above = above.size();
    }
  }
  // Replay the best step.
  above.resize(best_above);
  Split split;
  split.label.assign(n, -1);
  for (int k : above) split.label[k] = 2;
  std::vector<int> rest;
  {
    // The open subtrees at the best step: the roots and the children of opened rows, unopened.
    std::vector<int> candidates = roots;
    for (int k : above)
      for (int c = child_head[k]; c >= 0; c = next_sibling[c]) candidates.push_back(c);
    for (int c : candidates)
      if (split.label[c] != 2) rest.push_back(c);
  }
  std::vector<int> bin;
  const double larger = two_bins(rest, work, &bin);
  for (std::size_t r = 0; r < rest.size(); ++r)
    split.label[rest[r]] = static_cast<signed char>(bin[r]);
  for (int k = n - 1; k >= 0; --k)
    if (split.label[k] < 0) split.label[k] = split.label[parent[k]];  // the parent comes after
  double parallel = 0;
  for (int r : rest) parallel += work[r];
  split.parallel_share = total > 0 ? (parallel - larger) / total : 0;
  return split;
}

// Runs work(0) and work(1), each once, on this thread and, when `two`, a second one: each
// thread takes the next part not yet taken, so when the machine is loaded and the second thread
// starts late, this one does both parts rather than wait for it (what a part computes does not
// depend on the thread that runs it). Rethrows the first failure. A std::thread, not OpenMP: the
// factorisation runs inside the pipeline's two-thread region (beside the facets' targets), where
// a nested OpenMP region would get one thread.
template <typename Work>
void in_two(bool two, Work&& work) {
  std::atomic<int> next{0};
  std::exception_ptr failure[2];
  auto take = [&] {
    for (int part; (part = next.fetch_add(1)) < 2;) {
      try {
        work(part);
      } catch (...) {
        failure[part] = std::current_exception();
      }
    }
  };
  std::thread other;
  if (two) {
    try {
      other = std::thread(take);
    } catch (const std::system_error&) {
      // no second thread to be had: this one takes both parts
    }
  }
  take();
  if (other.joinable()) other.join();
  for (const std::exception_ptr& e : failure)
    if (e) std::rethrow_exception(e);
}

}  // namespace

SparseLdlt::SparseLdlt(const CsrView& a, double first_diagonal_shift, bool two_threads) {
  const int n = a.rows;
  n_ = n;
  if (n == 0) {
    column_start_.assign(1, 0);
    return;
  }

  // Ordering: AMD on the pattern of a (both triangles given, so A + A^T is a's own).
  perm_.resize(n);
  double control[AMD_CONTROL], info[AMD_INFO];
  amd_defaults(control);
  const int status = amd_order(n, a.start, a.column, perm_.data(), control, info);
  if (status == AMD_OUT_OF_MEMORY) throw std::bad_alloc();
  if (status != AMD_OK && status != AMD_OK_BUT_JUMBLED)
    throw SolverError("the sparse ordering failed (AMD status " + std::to_string(status) + ")");
  std::vector<int> inverse(n);
  for (int k = 0; k < n; ++k) inverse[perm_[k]] = k;

  two_threads = two_threads && n >= kParallelAbove;
  // The permuted matrix's lower triangle by rows, the diagonal included, in one pass into arrays
  // as long as a's (left uninitialised, as L's arrays below: only what is written is touched).
  // One thread: on two, the two passes this needs cost two more meetings of the threads, each a
  // time slice on a loaded machine, for 0.005 s saved on a quiet one.
  std::vector<int> lower_start(n + 1, 0);
  const std::unique_ptr<int[]> lower_column(new int[a.nonzeros()]);
  const std::unique_ptr<double[]> lower_value(new double[a.nonzeros()]);
  for (int k = 0, q = 0; k < n; ++k) {
    const int row = perm_[k];
    for (int p = a.start[row]; p < a.start[row + 1]; ++p) {
      const int j = inverse[a.column[p]];
      if (j > k) continue;
      lower_column[q] = j;
      lower_value[q] = a.value[p] + (row == 0 && a.column[p] == 0 ? first_diagonal_shift : 0.0);
      ++q;
    }
    lower_start[k + 1] = q;
  }

  // The elimination tree (Liu's algorithm: each row's entries climb to their subtrees' roots,
  // with path compression), then each column's count of L. The counts are the expensive part
  // (a climb per entry of L), so they are split as the numeric phase below is: the rows of two
  // subtrees on two threads, then the rows above, their climbs into each subtree by that
  // subtree's thread and the rest on one (a climb leaves a subtree where it enters the rows
  // above: `enter`). This split weighs each row as 1 (the counts are not known yet).
  std::vector<int> parent(n, -1), fill(n, 0);
  {
    std::vector<int> ancestor(n, -1);
    for (int k = 0; k < n; ++k)
      for (int p = lower_start[k]; p < lower_start[k + 1]; ++p) {
        int r = lower_column[p];
        if (r >= k) continue;
        while (ancestor[r] >= 0 && ancestor[r] != k) {
          const int next = ancestor[r];
          ancestor[r] = k;
          r = next;
        }
        if (ancestor[r] < 0) {
          ancestor[r] = k;
          parent[r] = k;
        }
      }
  }
  std::vector<int> flag(n, -1), other_flag;
  {
    Split counting = split_tree(parent, std::vector<double>(n, 1.0));
    const bool split = counting.parallel_share >= kMinParallelShare;
    if (!split) counting.label.assign(n, 0);
    const signed char* part = counting.label.data();
    std::vector<int> enter(split ? n : 0, -1);
    if (split)
      for (int k = n - 1; k >= 0; --k)
        if (part[k] != 2 && parent[k] >= 0)
          enter[k] = part[parent[k]] == 2 ? parent[k] : enter[parent[k]];
    if (split) other_flag.assign(n, -1);
    auto count_subtree = [&](int which) {
      int* mark = which ? other_flag.data() : flag.data();
      for (int k = 0; k < n; ++k) {
        if (part[k] == which) {
          mark[k] = k;
          for (int p = lower_start[k]; p < lower_start[k + 1]; ++p)
            for (int i = lower_column[p]; mark[i] != k; i = parent[i]) {
              ++fill[i];
              mark[i] = k;
            }
        } else if (part[k] == 2) {
          for (int p = lower_start[k]; p < lower_start[k + 1]; ++p)
            for (int i = lower_column[p]; part[i] == which && mark[i] != k; i = parent[i]) {
              ++fill[i];
              mark[i] = k;
            }
        }
      }
    };
    if (split) {
      in_two(two_threads, count_subtree);
      for (int k = 0; k < n; ++k) {
        if (part[k] != 2) continue;
        flag[k] = k;
        for (int p = lower_start[k]; p < lower_start[k + 1]; ++p) {
          const int j = lower_column[p];
          for (int i = part[j] == 2 ? j : enter[j]; i >= 0 && flag[i] != k; i = parent[i]) {
            ++fill[i];
            flag[i] = k;
          }
        }
      }
    } else {
      count_subtree(0);
    }
  }
  // The numeric phase's work in column i: one pass over its entries so far for each of its
  // rows, 1 + 2 + ... + count.
  std::vector<double> column_work(n);
  for (int i = 0; i < n; ++i) column_work[i] = 0.5 * fill[i] * (fill[i] + 1.0);
  column_start_.resize(n + 1);
  column_start_[0] = 0;
  for (int k = 0; k < n; ++k) column_start_[k + 1] = column_start_[k] + fill[k];
  factor_nonzeros_ = static_cast<std::size_t>(column_start_[n]);
  row_index_.reset(new int[factor_nonzeros_]);
  value_.reset(new double[factor_nonzeros_]);
  diagonal_.resize(n);

  // The split is made whatever the thread count: the rows above the subtrees sum their parts in
  // an order it sets, and one thread must give the bits two give.
  Split split = split_tree(parent, column_work);
  const bool split_used = split.parallel_share >= kMinParallelShare;
  if (!split_used) split.label.assign(n, 0);
  const bool two = two_threads && split_used;
  parallel_share_ = two ? split.parallel_share : 0;
  const signed char* label = split.label.data();

  // AMD's order is nearly a postorder of the elimination tree, so each subtree's columns are
  // nearly one range (at 1024 px the labels change 4 times along the rows) and the two threads
  // write apart; postordering it exactly cost 0.015 s of copying and gained nothing measurable.
  //
  // Numeric, up-looking: row k of L solves L(0:k, 0:k) D y = a(0:k, k) over the rows its
  // pattern reaches in the elimination tree. A subtree's rows reach only its own columns, so
  // the two subtrees' rows run at once. A row above them (label 2) is done in three parts: its
  // columns in each subtree, by that subtree's thread (they need only that subtree's columns and
  // the entries earlier rows above put there, which the same thread wrote), then, on one thread,
  // its columns above, starting from the sum of the two parts' contributions.
  std::fill(fill.begin(), fill.end(), 0);
  struct Workspace {
    std::vector<double> y;
    std::vector<int> mark, pattern;
    // Per row above the subtrees, in order: the rows above it touched, their contributions,
    // and the pivot's.
    std::vector<int> touched, touched_start{0};
    std::vector<double> contribution, pivot_part;
  };
  Workspace space[2];
  std::vector<int> own_entries(split_used ? n : 0);  // a subtree column's entries from its rows
  int failed_row[2] = {-1, -1};
  auto prepare = [&](Workspace& s) {
    if (s.y.empty()) {
      s.y.assign(n, 0.0);
      s.mark.assign(n, -1);
      s.pattern.resize(n);
    }
  };
  // Row k's columns pattern[top..n), in order: each column's update of y, then L(k, i) stored
  // and its share taken from the pivot d; returns what is left of d.
  auto eliminate = [&](int k, int top, double* y, const int* pattern, double d) {
    for (; top < n; ++top) {
      const int i = pattern[top];
      const double yi = y[i];
      y[i] = 0;
      const int end = column_start_[i] + fill[i];
      for (int p = column_start_[i]; p < end; ++p) y[row_index_[p]] -= value_[p] * yi;
      const double l = yi / diagonal_[i];
      d -= l * yi;
      row_index_[end] = k;
      value_[end] = l;
      ++fill[i];
    }
    return d;
  };
  // Rows of subtree `which` (or all rows, unsplit), then that subtree's parts of the rows above.
  auto factor_subtree = [&](int which) {
    Workspace& s = space[which];
    prepare(s);
    double* y = s.y.data();
    int* mark = s.mark.data();
    int* pattern = s.pattern.data();
    for (int k = 0; k < n; ++k) {
      if (label[k] != which) continue;
      int top = n;
      mark[k] = k;
      for (int p = lower_start[k]; p < lower_start[k + 1]; ++p) {
        const int j = lower_column[p];
        y[j] += lower_value[p];
        int len = 0;
        for (int i = j; mark[i] != k; i = parent[i]) {
          pattern[len++] = i;
          mark[i] = k;
        }
        while (len > 0) pattern[--top] = pattern[--len];
      }
      double d = y[k];
      y[k] = 0;
      d = eliminate(k, top, y, pattern, d);
      // As Eigen's SimplicialLDLT, which this replaced: only a zero pivot stops it.
      if (d == 0 || !std::isfinite(d)) {
        failed_row[which] = k;
        return;
      }
      diagonal_[k] = d;
    }
    if (!split_used) return;
    for (int i = 0; i < n; ++i)
      if (label[i] == which) own_entries[i] = fill[i];
    for (int k = 0; k < n; ++k) {
      if (label[k] != 2) continue;
      int top = n;
      for (int p = lower_start[k]; p < lower_start[k + 1]; ++p) {
        const int j = lower_column[p];
        if (label[j] != which) continue;
        y[j] += lower_value[p];
        int len = 0;
        for (int i = j; label[i] == which && mark[i] != k; i = parent[i]) {
          pattern[len++] = i;
          mark[i] = k;
        }
        while (len > 0) pattern[--top] = pattern[--len];
      }
      double d = 0;
      const std::size_t first = s.touched.size();
      for (; top < n; ++top) {
        const int i = pattern[top];
        const double yi = y[i];
        y[i] = 0;
        const int own = column_start_[i] + own_entries[i], end = column_start_[i] + fill[i];
        for (int p = column_start_[i]; p < own; ++p) y[row_index_[p]] -= value_[p] * yi;
        for (int p = own; p < end; ++p) {  // rows above, before k
          const int r = row_index_[p];
          if (mark[r] != k) {
            mark[r] = k;
            s.touched.push_back(r);
          }
          y[r] -= value_[p] * yi;
        }
        const double l = yi / diagonal_[i];
        d -= l * yi;
        row_index_[end] = k;
        value_[end] = l;
        ++fill[i];
      }
      for (std::size_t t = first; t < s.touched.size(); ++t) {
        s.contribution.push_back(y[s.touched[t]]);
        y[s.touched[t]] = 0;
      }
      s.touched_start.push_back(static_cast<int>(s.touched.size()));
      s.pivot_part.push_back(d);
    }
  };
  // The rows above the subtrees, their columns above.
  auto factor_above = [&] {
    Workspace& s = space[0];
    double* y = s.y.data();
    int* mark = s.mark.data();
    int* pattern = s.pattern.data();
    std::size_t q = 0;  // the row's rank among the rows above
    for (int k = 0; k < n; ++k) {
      if (label[k] != 2) continue;
      int top = n;
      mark[k] = k;
      auto reach = [&](int j) {
        int len = 0;
        for (int i = j; mark[i] != k; i = parent[i]) {
          pattern[len++] = i;
          mark[i] = k;
        }
        while (len > 0) pattern[--top] = pattern[--len];
      };
      for (int p = lower_start[k]; p < lower_start[k + 1]; ++p) {
        const int j = lower_column[p];
        if (label[j] != 2) continue;
        y[j] += lower_value[p];
        reach(j);
      }
      double d = y[k];
      y[k] = 0;
      for (const Workspace& part : space) {
        for (int t = part.touched_start[q]; t < part.touched_start[q + 1]; ++t) {
          y[part.touched[t]] += part.contribution[t];
          reach(part.touched[t]);
        }
        d += part.pivot_part[q];
      }
      d = eliminate(k, top, y, pattern, d);
      if (d == 0 || !std::isfinite(d)) {
        failed_row[0] = k;
        return;
      }
      diagonal_[k] = d;
      ++q;
    }
  };
  if (split_used) {
    in_two(two, factor_subtree);
    if (failed_row[0] < 0 && failed_row[1] < 0) factor_above();
  } else {
    factor_subtree(0);
  }
  if (failed_row[0] >= 0 || failed_row[1] >= 0)
    throw SolverError("the sparse factorisation failed (matrix not positive definite)");
}

Eigen::VectorXd SparseLdlt::solve(const Eigen::VectorXd& b) const {
  const int n = n_;
  Eigen::VectorXd y(n);
  for (int k = 0; k < n; ++k) y[k] = b[perm_[k]];
  for (int j = 0; j < n; ++j) {
    const double yj = y[j];
    for (int p = column_start_[j]; p < column_start_[j + 1]; ++p)
      y[row_index_[p]] -= value_[p] * yj;
  }
  for (int j = 0; j < n; ++j) y[j] /= diagonal_[j];
  for (int j = n - 1; j >= 0; --j) {
    double yj = y[j];
    for (int p = column_start_[j]; p < column_start_[j + 1]; ++p)
      yj -= value_[p] * y[row_index_[p]];
    y[j] = yj;
  }
  Eigen::VectorXd x(n);
  for (int k = 0; k < n; ++k) x[perm_[k]] = y[k];
  return x;
}

}  // namespace basrelief::detail
