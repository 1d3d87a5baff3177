#pragma once
// Weighted centroidal Voronoi tessellation on the pixel grid (Du, Faber, Gunzburger 1999):
// each pixel goes to its nearest site, each movable site moves to the rho-weighted centroid of
// the pixels of its own region that chose it.
//
// Nearest sites are found exactly with a uniform bucket grid of sites, searched outward from the
// previous pixel's site: in scan order neighbouring pixels almost always share a site, so the
// search radius starts tight. Where sites are sparse (the background) a coarser bucket grid keeps
// the number of buckets visited small. Written by hand: OpenCV's labelled distance transform puts
// sites on pixel centres and is approximate, and a k-d tree query per pixel is 2-3 times slower.

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <vector>

namespace basrelief::detail {

struct CvtSites {
  std::vector<Eigen::Vector2d> position;  // x right, y up, pixel units
  std::vector<std::uint8_t> region;       // region label of each site
  std::vector<std::uint8_t> movable;      // 0 = anchored
};

struct CvtDomain {
  int width = 0, height = 0;
  const float* rho = nullptr;            // width * height, row-major from the top row
  const std::uint8_t* region = nullptr;  // width * height region labels
  const std::uint8_t* active = nullptr;  // width * height: 1 = pixel takes part
};

/// What lloyd_relaxation did.
struct LloydResult {
  /// The energy before each step, and after the last when it was asked for or when it stopped
  /// the relaxation.
  std::vector<double> energies;
  int iterations = 0;  ///< Lloyd steps done (sites moved).
};

/// Runs at most `iterations` Lloyd steps, stopping once the energy falls by less than
/// `min_relative_decrease`. The energy after the last step costs a labelling pass as long as a
/// step and decides nothing: it is measured only with `energy_after_last`.
/// `after_iteration` (may be empty) is called with the number of energies computed so far.
LloydResult lloyd_relaxation(const CvtDomain& domain, CvtSites& sites, int iterations,
                             double min_relative_decrease = 1e-3,
                             const std::function<void(int)>& after_iteration = {},
                             bool energy_after_last = true);

}  // namespace basrelief::detail
