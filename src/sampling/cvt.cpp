#include "sampling/cvt.h"

#include <algorithm>
#include <cmath>

namespace basrelief::detail {

namespace {

// Sites bucketed by a square cell size, stored cell by cell (structure of arrays, floats) so the
// distance loop over a cell runs on contiguous memory and vectorises.
class SiteGrid {
 public:
  SiteGrid(const std::vector<Eigen::Vector2d>& sites, int width, int height, double cell)
      : cell_(cell), inv_cell_(1.0 / cell) {
    cols_ = static_cast<int>(std::ceil(width / cell)) + 1;
    rows_ = static_cast<int>(std::ceil(height / cell)) + 1;
    start_.assign(static_cast<std::size_t>(cols_) * rows_ + 1, 0);
    for (const auto& p : sites) ++start_[cell_of(p) + 1];
    for (std::size_t i = 1; i < start_.size(); ++i) start_[i] += start_[i - 1];
    x_.resize(sites.size());
    y_.resize(sites.size());
    id_.resize(sites.size());
    std::vector<int> fill(start_.begin(), start_.end() - 1);
    for (std::size_t s = 0; s < sites.size(); ++s) {
      const int k = fill[cell_of(sites[s])]++;
      x_[k] = static_cast<float>(sites[s].x());
      y_[k] = static_cast<float>(sites[s].y());
      id_[k] = static_cast<int>(s);
    }
  }

  [[nodiscard]] double cell() const { return cell_; }

  // Some site close to p (from the nearest non-empty ring of cells), as a search start. Only
  // each ring's border is visited, so the cost is at most the number of cells.
  [[nodiscard]] int any_near(float px, float py) const {
    const int c = std::clamp(static_cast<int>(px * inv_cell_), 0, cols_ - 1);
    const int r = std::clamp(static_cast<int>(py * inv_cell_), 0, rows_ - 1);
    auto site_in = [&](int gr, int gc) {
      if (gr < 0 || gc < 0 || gr >= rows_ || gc >= cols_) return -1;
      const std::size_t g = static_cast<std::size_t>(gr) * cols_ + gc;
      return start_[g + 1] > start_[g] ? id_[start_[g]] : -1;
    };
    for (int ring = 0; ring < std::max(cols_, rows_); ++ring) {
      for (int gc = c - ring; gc <= c + ring; ++gc)
        for (int gr : {r - ring, r + ring})
          if (const int s = site_in(gr, gc); s >= 0) return s;
      for (int gr = r - ring + 1; gr <= r + ring - 1; ++gr)
        for (int gc : {c - ring, c + ring})
          if (const int s = site_in(gr, gc); s >= 0) return s;
    }
    return 0;
  }

  // Nearest site to p among those within sqrt(best_d2) of it; updates best and best_d2.
  void refine(float px, float py, int& best, float& best_d2) const {
    const float r = std::sqrt(best_d2);
    const int c0 = std::clamp(static_cast<int>((px - r) * inv_cell_), 0, cols_ - 1);
    const int c1 = std::clamp(static_cast<int>((px + r) * inv_cell_), 0, cols_ - 1);
    const int r0 = std::clamp(static_cast<int>((py - r) * inv_cell_), 0, rows_ - 1);
    const int r1 = std::clamp(static_cast<int>((py + r) * inv_cell_), 0, rows_ - 1);
    for (int gr = r0; gr <= r1; ++gr) {
      // Cells of one grid row are contiguous: one run from c0 to c1.
      const std::size_t g0 = static_cast<std::size_t>(gr) * cols_ + c0,
                        g1 = static_cast<std::size_t>(gr) * cols_ + c1;
      for (int k = start_[g0]; k < start_[g1 + 1]; ++k) {
        const float dx = x_[k] - px, dy = y_[k] - py;
        const float d2 = dx * dx + dy * dy;
        // Ties go to the lower index, so the result does not depend on the search order. Without
        // branches: which site wins is a coin toss the branch predictor loses.
        const bool closer = (d2 < best_d2) | ((d2 == best_d2) & (id_[k] < best));
        best_d2 = closer ? d2 : best_d2;
        best = closer ? id_[k] : best;
      }
    }
  }

 private:
  std::size_t cell_of(const Eigen::Vector2d& p) const {
    const int c = std::clamp(static_cast<int>(p.x() * inv_cell_), 0, cols_ - 1);
    const int r = std::clamp(static_cast<int>(p.y() * inv_cell_), 0, rows_ - 1);
    return static_cast<std::size_t>(r) * cols_ + c;
  }
  double cell_, inv_cell_;
  int cols_ = 0, rows_ = 0;
  std::vector<int> start_;
  std::vector<float> x_, y_;
  std::vector<int> id_;
};

}  // namespace

LloydResult lloyd_relaxation(const CvtDomain& domain, CvtSites& sites, int iterations,
                             double min_relative_decrease,
                             const std::function<void(int)>& after_iteration,
                             bool energy_after_last) {
  const int w = domain.width, h = domain.height;
  const std::size_t n = sites.position.size();
  LloydResult result;
  std::vector<double>& energies = result.energies;
  if (n == 0) return result;
  std::vector<double> mass(n), sx(n), sy(n);
  // Pixels are labelled with their nearest site in parallel, a band of rows at a time, and then
  // summed into the sites in scan order by one thread: the sums are the same whatever the number
  // of threads (per-thread partial sums were not), and the band bounds the labels' memory. Bands
  // of four million pixels (32 MB of labels): each band ends in a barrier, which costs a time
  // slice when the cores are shared.
  const int band = std::max(1, std::min(h, (1 << 22) / std::max(1, w)));
  std::vector<int> label(static_cast<std::size_t>(band) * w);
  std::vector<float> label_d2(label.size());
  double energy = 0;

  for (int it = 0; it <= iterations; ++it) {
    if (it == iterations && !energy_after_last) break;
    const SiteGrid fine(sites.position, w, h, 2.0), coarse(sites.position, w, h, 16.0);
    std::fill(mass.begin(), mass.end(), 0.0);
    std::fill(sx.begin(), sx.end(), 0.0);
    std::fill(sy.begin(), sy.end(), 0.0);
    energy = 0;
    for (int r0 = 0; r0 < h; r0 += band) {
      const int r1 = std::min(h, r0 + band);
#pragma omp parallel
      {
        // The search starts from the nearest site of the pixel before (in the row) or above (at
        // a row's start): a ring search per row cost O(rows x distance^2) and took minutes on a
        // 2 x 100000 strip with sites thousands of pixels apart. The answer does not depend on
        // the start (ties go to the lower index).
        int row_start = -1, previous_row = -2;
#pragma omp for schedule(dynamic, 8)
        for (int r = r0; r < r1; ++r) {
          const double y = h - r - 0.5;
          if (row_start < 0 || previous_row != r - 1)
            row_start = coarse.any_near(0.5f, static_cast<float>(y));
          previous_row = r;
          int hint = row_start;
          bool first = true;
          for (int c = 0; c < w; ++c) {
            const std::size_t i = static_cast<std::size_t>(r) * w + c;
            if (!domain.active[i]) continue;
            const float px = static_cast<float>(c + 0.5), py = static_cast<float>(y);
            int best = hint;
            const float hx = static_cast<float>(sites.position[hint].x()) - px;
            const float hy = static_cast<float>(sites.position[hint].y()) - py;
            float best_d2 = (hx * hx + hy * hy) * (1 + 1e-6f) + 1e-6f;
            (best_d2 <= 16 * fine.cell() * fine.cell() ? fine : coarse)
                .refine(px, py, best, best_d2);
            hint = best;
            if (first) {
              row_start = best;
              first = false;
            }
            const std::size_t l = static_cast<std::size_t>(r - r0) * w + c;
            label[l] = best;
            label_d2[l] = best_d2;
          }
        }
      }
      for (int r = r0; r < r1; ++r) {
        const double y = h - r - 0.5;
        for (int c = 0; c < w; ++c) {
          const std::size_t i = static_cast<std::size_t>(r) * w + c;
          if (!domain.active[i]) continue;
          const std::size_t l = static_cast<std::size_t>(r - r0) * w + c;
          const int best = label[l];
          const double weight = domain.rho[i];
          energy += weight * static_cast<double>(label_d2[l]);
          if (sites.movable[best] && sites.region[best] == domain.region[i]) {
            mass[best] += weight;
            sx[best] += weight * (c + 0.5);
            sy[best] += weight * y;
          }
        }
      }
    }
    energies.push_back(energy);
    if (after_iteration) after_iteration(static_cast<int>(energies.size()));
    const std::size_t m = energies.size();
    if (it == iterations ||
        (m >= 2 && energies[m - 2] - energies[m - 1] < min_relative_decrease * energies[m - 2]))
      break;
    for (std::size_t s = 0; s < n; ++s) {
      if (!sites.movable[s] || mass[s] <= 0) continue;
      const Eigen::Vector2d centroid(sx[s] / mass[s], sy[s] / mass[s]);
      // A centroid of a non-convex cell can fall outside the site's region: stay then.
      const int c = std::clamp(static_cast<int>(centroid.x()), 0, w - 1);
      const int r = std::clamp(static_cast<int>(h - centroid.y()), 0, h - 1);
      const std::size_t i = static_cast<std::size_t>(r) * w + c;
      if (domain.active[i] && domain.region[i] == sites.region[s]) sites.position[s] = centroid;
    }
    ++result.iterations;
  }
  return result;
}

}  // namespace basrelief::detail
