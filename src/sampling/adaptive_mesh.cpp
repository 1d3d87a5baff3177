// The feature-aware adaptive planar mesh: anchors on the outline and the image border, sites
// seeded from rho, Lloyd relaxation, Delaunay triangulation.
#include <CGAL/Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>

#include "basrelief/features.h"
#include "basrelief/sampling.h"
#include "sampling/cvt.h"

namespace basrelief {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using VertexBase = CGAL::Triangulation_vertex_base_with_info_2<int, Kernel>;
using Tds = CGAL::Triangulation_data_structure_2<VertexBase>;
using Delaunay = CGAL::Delaunay_triangulation_2<Kernel, Tds>;

// A double in [0, 1) from 53 random bits; std::uniform_real_distribution is
// implementation-defined, and the same seed must give the same mesh everywhere.
double unit_random(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

enum : std::uint8_t { kBackground = 0, kObject = 1 };

}  // namespace

Eigen::Vector3d sample_normal(const NormalImage& image, double x, double y) {
  // Continuous pixel coordinates: pixel (c, r) has its centre at (c + 0.5, H - r - 0.5).
  const double u = std::clamp(x - 0.5, 0.0, image.width - 1.0);
  const double v = std::clamp(image.height - y - 0.5, 0.0, image.height - 1.0);
  const int c0 = std::min(static_cast<int>(u), image.width - 2),
            r0 = std::min(static_cast<int>(v), image.height - 2);
  const double fu = u - c0, fv = v - r0;
  const Eigen::Vector3d n00 = image.normals[image.index(c0, r0)].cast<double>();
  const Eigen::Vector3d n10 = image.normals[image.index(c0 + 1, r0)].cast<double>();
  const Eigen::Vector3d n01 = image.normals[image.index(c0, r0 + 1)].cast<double>();
  const Eigen::Vector3d n11 = image.normals[image.index(c0 + 1, r0 + 1)].cast<double>();
  const Eigen::Vector3d n =
      (1 - fv) * ((1 - fu) * n00 + fu * n10) + fv * ((1 - fu) * n01 + fu * n11);
  const double len = n.norm();
  return len > 1e-12 ? Eigen::Vector3d(n / len) : Eigen::Vector3d::UnitZ();
}

namespace {

// adaptive_mesh with a density of its own: the background's is written into it, and it is freed
// (with the other per-pixel arrays) before the triangulation, whose structure is the meshing's
// peak (CGAL's faces and vertices: 25 bytes a pixel at the default density).
PlanarMesh adaptive_mesh_of(const NormalImage& image, std::vector<float> rho,
                            const AdaptiveMeshOptions& options, AdaptiveMeshReport* report) {
  const int w = image.width, h = image.height;
  const std::size_t n = image.pixel_count();
  if (rho.size() != n) throw InvalidInputError("the density does not match the image");
  if (std::find(image.foreground.begin(), image.foreground.end(), 1) == image.foreground.end())
    throw InvalidInputError("the image has no foreground pixels");
  if (!(options.density_scale > 0)) throw InvalidInputError("the density scale must be > 0");
  AdaptiveMeshReport local;
  AdaptiveMeshReport& rep = report ? *report : local;
  rep = AdaptiveMeshReport{};
  auto t = Clock::now();

  const std::uint8_t* fg = image.foreground.data();
  // Background density: spacing <= grading * (distance to the object).
  if (!options.cutout && options.background_grading > 0) {
    const std::vector<float> distance = distance_to(image.foreground, w, h);
    const double g2 =
        options.background_grading * options.background_grading * options.density_scale;
#pragma omp parallel for schedule(dynamic, 16)
    for (int r = 0; r < h; ++r)
      for (int c = 0; c < w; ++c) {
        const std::size_t i = static_cast<std::size_t>(r) * w + c;
        if (fg[i]) continue;
        const double d = std::max(1.0f, distance[i]);
        rho[i] = std::min(rho[i], static_cast<float>(1.0 / (g2 * d * d)));
      }
  }
  auto at = [&](int c, int r) { return fg[static_cast<std::size_t>(r) * w + c]; };
  // Pixels on either side of the outline (8-neighbourhood), and object pixels on the image
  // border, become anchored sites: the triangulation then follows the outline pixel by pixel,
  // as the full-resolution grid does, and holds the background side at 0.
  std::vector<std::uint8_t> anchor(n, 0), active(n, 0), region(n, 0);
#pragma omp parallel for schedule(dynamic, 16)
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const std::size_t i = static_cast<std::size_t>(r) * w + c;
      region[i] = fg[i] ? kObject : kBackground;
      bool next_to_other = false;
      for (int dr = -1; dr <= 1 && !next_to_other; ++dr)
        for (int dc = -1; dc <= 1; ++dc) {
          const int cc = c + dc, rr = r + dr;
          if (cc < 0 || rr < 0 || cc >= w || rr >= h) continue;
          if (at(cc, rr) != fg[i]) {
            next_to_other = true;
            break;
          }
        }
      const bool on_border = c == 0 || r == 0 || c == w - 1 || r == h - 1;
      anchor[i] = next_to_other || (fg[i] && on_border);
      active[i] = options.cutout ? (fg[i] || next_to_other) : 1;
    }

  detail::CvtSites sites;
  auto add_site = [&](double x, double y, std::uint8_t reg, bool movable) {
    sites.position.emplace_back(x, y);
    sites.region.push_back(reg);
    sites.movable.push_back(movable ? 1 : 0);
  };
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      if (anchor[static_cast<std::size_t>(r) * w + c])
        add_site(c + 0.5, h - r - 0.5, fg[static_cast<std::size_t>(r) * w + c], false);
  if (!options.cutout) {
    // The plaque's border: its corners, and background border pixels spaced as the density asks
    // (local spacing 1 / sqrt(scale * rho)).
    auto walk = [&](int c0, int r0, int dc, int dr, int steps) {
      double travelled = 1e9;  // place the first one
      for (int k = 0; k < steps; ++k) {
        const int c = c0 + k * dc, r = r0 + k * dr;
        const std::size_t i = static_cast<std::size_t>(r) * w + c;
        const double spacing = 1.0 / std::sqrt(options.density_scale * std::max(rho[i], 1e-12f));
        if (!anchor[i] && !fg[i] && travelled >= spacing) {
          add_site(c + 0.5, h - r - 0.5, kBackground, false);
          anchor[i] = 1;
          travelled = 0;
        }
        travelled += 1;
      }
    };
    walk(0, 0, 1, 0, w);
    walk(w - 1, 0, 0, 1, h);
    walk(w - 1, h - 1, -1, 0, w);
    walk(0, h - 1, 0, -1, h);
    for (auto [c, r] : {std::pair{0, 0}, {w - 1, 0}, {0, h - 1}, {w - 1, h - 1}}) {
      const std::size_t i = static_cast<std::size_t>(r) * w + c;
      if (!anchor[i]) {
        add_site(c + 0.5, h - r - 0.5, fg[i], false);
        anchor[i] = 1;
      }
    }
  }
  rep.anchors = sites.position.size();

  // Seed the remaining sites by sampling rho over the free pixels of each region: site k goes to
  // the first free pixel whose running sum of rho exceeds u_k. The draws are sorted and the
  // running sum swept once, instead of a binary search per draw in a table of running sums: that
  // table cost 16 bytes a pixel and the searches a cache miss per step (1.4 s at 4096 px). The
  // sums are formed in the same order, so the pixels are the same.
  double total = 0, free_total = 0;
  std::size_t free_pixels = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!active[i]) continue;
    total += rho[i];
    if (anchor[i]) continue;
    ++free_pixels;
    free_total = (free_pixels == 1 ? 0.0 : free_total) + rho[i];
  }
  rep.predicted_sites = options.density_scale * total;
  // At most one free site per free pixel: more would not make a finer mesh (the pixel grid is the
  // finest), only a larger one, and a huge density scale would otherwise exhaust memory.
  const double free_sites = std::min(rep.predicted_sites - static_cast<double>(rep.anchors),
                                     static_cast<double>(free_pixels));
  const long wanted = free_sites > 0 ? std::lround(free_sites) : 0;
  std::mt19937_64 rng(options.seed);
  if (wanted > 0 && free_pixels > 0) {
    struct Draw {
      double u, jx, jy;
    };
    std::vector<Draw> draws(static_cast<std::size_t>(wanted));
    for (Draw& d : draws) {
      d.u = unit_random(rng) * free_total;
      d.jx = unit_random(rng);
      d.jy = unit_random(rng);
    }
    // Sorted as (u, draw) pairs rather than as indices compared through the draws: the same
    // order up to ties of u, which do not matter (a draw's pixel depends on its u alone), without
    // a cache miss per comparison.
    std::vector<std::pair<double, std::uint32_t>> by_u(draws.size());
    for (std::size_t k = 0; k < by_u.size(); ++k)
      by_u[k] = {draws[k].u, static_cast<std::uint32_t>(k)};
    std::sort(by_u.begin(), by_u.end());
    std::vector<std::uint32_t> order(draws.size());
    for (std::size_t k = 0; k < order.size(); ++k) order[k] = by_u[k].second;
    std::vector<std::pair<double, std::uint32_t>>().swap(by_u);
    std::vector<std::size_t> pixel_of(draws.size());
    std::size_t i = 0, j = 0;  // current free pixel, its rank among the free pixels
    auto next_free = [&](std::size_t from) {
      while (from < n && (!active[from] || anchor[from])) ++from;
      return from;
    };
    i = next_free(0);
    double running = rho[i];  // the running sum up to and including pixel i
    for (std::uint32_t k : order) {
      // upper_bound: the first free pixel whose running sum exceeds u (the last if none does).
      while (running <= draws[k].u && j + 1 < free_pixels) {
        i = next_free(i + 1);
        ++j;
        running += rho[i];
      }
      pixel_of[k] = i;
    }
    for (std::size_t k = 0; k < draws.size(); ++k) {
      const std::size_t p = pixel_of[k];
      const int c = static_cast<int>(p % w), r = static_cast<int>(p / w);
      // Jitter inside the pixel, away from its edges so no two sites coincide exactly, and inside
      // the rectangle of pixel centres that the mesh covers (Lloyd centroids stay in it too).
      const double x = std::clamp(c + 0.05 + 0.9 * draws[k].jx, 0.5, w - 0.5);
      const double y = std::clamp(h - r - 1 + 0.05 + 0.9 * draws[k].jy, 0.5, h - 0.5);
      add_site(x, y, region[p], true);
    }
  }
  rep.seconds_seeding = seconds_since(t);
  // Shares of a typical run: seeding 15%, Lloyd 45%, Delaunay 40%.
  auto progress = [&](double fraction) {
    if (options.progress) options.progress("resample", fraction);
  };
  progress(0.15);

  {
    // Number the sites along a Z-order curve: neighbours in the plane become neighbours in
    // memory, which Lloyd's accumulation, the assembly and the factorisation all feel (measured:
    // assembly 0.062 -> 0.034 s, factorisation 0.216 -> 0.193 s at 120k unknowns).
    auto morton = [](const Eigen::Vector2d& p) {
      auto spread = [](std::uint64_t v) {
        v &= 0xffffffffULL;
        v = (v | (v << 16)) & 0x0000ffff0000ffffULL;
        v = (v | (v << 8)) & 0x00ff00ff00ff00ffULL;
        v = (v | (v << 4)) & 0x0f0f0f0f0f0f0f0fULL;
        v = (v | (v << 2)) & 0x3333333333333333ULL;
        v = (v | (v << 1)) & 0x5555555555555555ULL;
        return v;
      };
      return spread(static_cast<std::uint64_t>(p.x() * 16)) |
             (spread(static_cast<std::uint64_t>(p.y() * 16)) << 1);
    };
    std::vector<std::pair<std::uint64_t, std::size_t>> keys(sites.position.size());
    for (std::size_t s = 0; s < keys.size(); ++s) keys[s] = {morton(sites.position[s]), s};
    std::sort(keys.begin(), keys.end());
    detail::CvtSites sorted;
    sorted.position.reserve(keys.size());
    sorted.region.reserve(keys.size());
    sorted.movable.reserve(keys.size());
    for (const auto& [key, s] : keys) {
      sorted.position.push_back(sites.position[s]);
      sorted.region.push_back(sites.region[s]);
      sorted.movable.push_back(sites.movable[s]);
    }
    sites = std::move(sorted);
  }
  t = Clock::now();
  detail::CvtDomain domain{w, h, rho.data(), region.data(), active.data()};
  detail::LloydResult lloyd = detail::lloyd_relaxation(
      domain, sites, options.cvt_iterations, 5e-3,
      [&](int energies) {
        progress(0.15 + 0.45 * std::min(1.0, energies / (options.cvt_iterations + 1.0)));
      },
      options.final_cvt_energy);
  progress(0.6);
  rep.cvt_energy = std::move(lloyd.energies);
  rep.cvt_iterations = lloyd.iterations;
  rep.seconds_cvt = seconds_since(t);
  for (auto* pixels : {&anchor, &active, &region}) std::vector<std::uint8_t>().swap(*pixels);
  std::vector<float>().swap(rho);

  t = Clock::now();
  // Sites the triangulation kept (two sites at one position merge into one vertex), and its
  // faces; the triangulation itself is gone before the mesh's arrays are made.
  std::vector<int> vertex_of(sites.position.size(), -1);
  int count = 0;
  std::vector<std::array<int, 3>> faces;
  {
    std::vector<std::pair<Kernel::Point_2, int>> points;
    points.reserve(sites.position.size());
    for (std::size_t s = 0; s < sites.position.size(); ++s)
      points.emplace_back(Kernel::Point_2(sites.position[s].x(), sites.position[s].y()),
                          static_cast<int>(s));
    const Delaunay dt(points.begin(), points.end());
    std::vector<std::pair<Kernel::Point_2, int>>().swap(points);
    for (auto v = dt.finite_vertices_begin(); v != dt.finite_vertices_end(); ++v)
      vertex_of[v->info()] = 0;
    for (std::size_t s = 0; s < sites.position.size(); ++s)
      if (vertex_of[s] == 0) vertex_of[s] = count++;
    faces.reserve(dt.number_of_faces());
    for (auto f = dt.finite_faces_begin(); f != dt.finite_faces_end(); ++f) {
      const int a = f->vertex(0)->info(), b = f->vertex(1)->info(), c = f->vertex(2)->info();
      if (options.cutout && sites.region[a] == kBackground && sites.region[b] == kBackground &&
          sites.region[c] == kBackground)
        continue;
      faces.push_back({a, b, c});
    }
  }
  // Deterministic order: CGAL's face order depends on its internal memory layout.
  for (auto& f : faces) std::rotate(f.begin(), std::min_element(f.begin(), f.end()), f.end());
  std::sort(faces.begin(), faces.end());

  std::vector<int> used(sites.position.size(), 0);
  for (const auto& f : faces)
    for (int s : f) used[s] = 1;
  std::vector<int> index(sites.position.size(), -1);
  count = 0;
  for (std::size_t s = 0; s < sites.position.size(); ++s)
    if (used[s] && vertex_of[s] >= 0) index[s] = count++;

  PlanarMesh mesh;
  mesh.vertices.resize(count, 2);
  mesh.normals.resize(count, 3);
  mesh.fixed.resize(static_cast<std::size_t>(count));
  for (std::size_t s = 0; s < sites.position.size(); ++s) {
    const int v = index[s];
    if (v < 0) continue;
    mesh.vertices.row(v) = sites.position[s].transpose();
    const bool object = sites.region[s] == kObject;
    mesh.normals.row(v) =
        object ? sample_normal(image, sites.position[s].x(), sites.position[s].y()).transpose()
               : Eigen::RowVector3d(0, 0, 1);
    mesh.fixed[static_cast<std::size_t>(v)] = object ? 0 : 1;
  }
  mesh.triangles.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (std::size_t f = 0; f < faces.size(); ++f)
    for (int k = 0; k < 3; ++k)
      mesh.triangles(static_cast<Eigen::Index>(f), k) = index[faces[f][k]];
  rep.sites = static_cast<std::size_t>(count);
  rep.seconds_delaunay = seconds_since(t);
  return mesh;
}

}  // namespace

PlanarMesh adaptive_mesh(const NormalImage& image, const std::vector<float>& rho,
                         const AdaptiveMeshOptions& options, AdaptiveMeshReport* report) {
  if (rho.size() != image.pixel_count())
    throw InvalidInputError("the density does not match the image");
  return adaptive_mesh_of(image, rho, options, report);
}

PlanarMesh adaptive_mesh(const NormalImage& image, std::vector<float>&& rho,
                         const AdaptiveMeshOptions& options, AdaptiveMeshReport* report) {
  return adaptive_mesh_of(image, std::move(rho), options, report);
}

PlanarMesh adaptive_mesh_with_facets(const NormalImage& image, const std::vector<float>& rho,
                                     const AdaptiveMeshOptions& options, std::size_t target_facets,
                                     AdaptiveMeshReport* report, int* rounds, double* density_scale,
                                     double tolerance, int max_rounds) {
  if (target_facets < 2)
    throw InvalidInputError(
        "a mesh needs at least 2 triangles, not " + std::to_string(target_facets), "triangles");
  AdaptiveMeshOptions current = options;
  PlanarMesh mesh = adaptive_mesh(image, rho, current, report);
  int done = 1;
  const double target = static_cast<double>(target_facets);
  double s0 = current.density_scale, f0 = static_cast<double>(mesh.triangles.rows());
  double slope = 1.0;
  while (std::abs(f0 - target) > tolerance * target && done < max_rounds) {
    const double s1 = s0 * std::pow(target / f0, 1.0 / slope);
    current.density_scale = s1;
    mesh = adaptive_mesh(image, rho, current, report);
    const double f1 = static_cast<double>(mesh.triangles.rows());
    ++done;
    if (f1 != f0 && s1 != s0) slope = std::clamp(std::log(f1 / f0) / std::log(s1 / s0), 0.3, 3.0);
    s0 = s1;
    f0 = f1;
  }
  if (rounds) *rounds = done;
  if (density_scale) *density_scale = current.density_scale;
  return mesh;
}

std::size_t count_object_facets(const PlanarMesh& mesh) {
  std::size_t n = 0;
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f)
    n += !(mesh.fixed[static_cast<std::size_t>(mesh.triangles(f, 0))] &&
           mesh.fixed[static_cast<std::size_t>(mesh.triangles(f, 1))] &&
           mesh.fixed[static_cast<std::size_t>(mesh.triangles(f, 2))]);
  return n;
}

}  // namespace basrelief
