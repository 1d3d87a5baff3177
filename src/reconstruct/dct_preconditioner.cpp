#include "reconstruct/dct_preconditioner.h"

#include <fftw3.h>

#include <cmath>
#include <mutex>

namespace basrelief::detail {

std::optional<LatticeLayout> lattice_layout(const Points2& vertices) {
  if (vertices.rows() == 0) return std::nullopt;
  const Eigen::Index n = vertices.rows();
  std::vector<long> col(static_cast<std::size_t>(n)), row_up(static_cast<std::size_t>(n));
  long min_c = 0, max_c = 0, min_r = 0, max_r = 0;
  for (Eigen::Index v = 0; v < n; ++v) {
    const double cx = vertices(v, 0) - 0.5, cy = vertices(v, 1) - 0.5;
    const double rx = std::round(cx), ry = std::round(cy);
    if (std::abs(cx - rx) > 1e-9 || std::abs(cy - ry) > 1e-9) return std::nullopt;
    col[v] = static_cast<long>(rx);
    row_up[v] = static_cast<long>(ry);
    if (v == 0 || col[v] < min_c) min_c = col[v];
    if (v == 0 || col[v] > max_c) max_c = col[v];
    if (v == 0 || row_up[v] < min_r) min_r = row_up[v];
    if (v == 0 || row_up[v] > max_r) max_r = row_up[v];
  }
  LatticeLayout layout;
  layout.width = static_cast<int>(max_c - min_c + 1);
  layout.height = static_cast<int>(max_r - min_r + 1);
  // A sparse point set spread over a huge box is no grid worth transforming.
  if (static_cast<double>(layout.width) * layout.height > 4.0 * static_cast<double>(n) + 64)
    return std::nullopt;
  layout.site.resize(static_cast<std::size_t>(n));
  for (Eigen::Index v = 0; v < n; ++v)
    layout.site[v] = static_cast<int>((row_up[v] - min_r) * layout.width + (col[v] - min_c));
  return layout;
}

struct DctPreconditioner::Impl {
  int width = 0, height = 0;
  std::vector<int> free_site;
  std::vector<double> inverse_symbol;  // includes the 1 / (4 W H) of the unnormalised DCT pair
  double* work = nullptr;
  fftw_plan forward = nullptr, backward = nullptr;
  ~Impl() {
    if (forward) fftw_destroy_plan(forward);
    if (backward) fftw_destroy_plan(backward);
    if (work) fftw_free(work);
  }
};

namespace {
// FFTW's planner is not thread-safe.
std::mutex& planner_mutex() {
  static std::mutex m;
  return m;
}
}  // namespace

DctPreconditioner::DctPreconditioner(const LatticeLayout& layout,
                                     const std::vector<int>& free_to_vertex, double axis_weight,
                                     double diagonal_weight, double shift)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.width = layout.width;
  m.height = layout.height;
  m.free_site.resize(free_to_vertex.size());
  for (std::size_t i = 0; i < free_to_vertex.size(); ++i)
    m.free_site[i] = layout.site[static_cast<std::size_t>(free_to_vertex[i])];
  const std::size_t total = static_cast<std::size_t>(m.width) * m.height;
  m.inverse_symbol.resize(total);
  const double norm = 4.0 * m.width * m.height;
  for (int l = 0; l < m.height; ++l) {
    const double cy = std::cos(M_PI * l / m.height);
    for (int k = 0; k < m.width; ++k) {
      const double cx = std::cos(M_PI * k / m.width);
      const double s =
          axis_weight * ((2 - 2 * cx) + (2 - 2 * cy)) + diagonal_weight * (2 - 2 * cx * cy) + shift;
      // The constant mode has symbol 0 when shift = 0: leave it out (pseudo-inverse). On the
      // free vertices the preconditioner stays positive definite as long as one vertex is fixed.
      m.inverse_symbol[static_cast<std::size_t>(l) * m.width + k] =
          s > 1e-14 ? 1.0 / (s * norm) : 0.0;
    }
  }
  m.work = fftw_alloc_real(total);
  std::lock_guard<std::mutex> lock(planner_mutex());
  m.forward = fftw_plan_r2r_2d(m.height, m.width, m.work, m.work, FFTW_REDFT10, FFTW_REDFT10,
                               FFTW_ESTIMATE);
  m.backward = fftw_plan_r2r_2d(m.height, m.width, m.work, m.work, FFTW_REDFT01, FFTW_REDFT01,
                                FFTW_ESTIMATE);
}

DctPreconditioner::~DctPreconditioner() = default;

void DctPreconditioner::apply(const Eigen::VectorXd& r, Eigen::VectorXd& z) const {
  const Impl& m = *impl_;
  const std::size_t total = static_cast<std::size_t>(m.width) * m.height;
  std::fill(m.work, m.work + total, 0.0);
  const int n = static_cast<int>(m.free_site.size());
  for (int i = 0; i < n; ++i) m.work[m.free_site[i]] = r[i];
  fftw_execute(m.forward);
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t i = 0; i < static_cast<std::ptrdiff_t>(total); ++i)
    m.work[i] *= m.inverse_symbol[i];
  fftw_execute(m.backward);
  z.resize(n);
  for (int i = 0; i < n; ++i) z[i] = m.work[m.free_site[i]];
}

}  // namespace basrelief::detail
