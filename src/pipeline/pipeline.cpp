// The stages in order, for make_relief and ReliefSession. Each stage's own rules (budgets,
// stop criteria, unit conversions) live with the stage; this file only sequences them, times
// them and gathers their figures.

#include "basrelief/pipeline.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <optional>
#include <stdexcept>
#include <utility>

#include "basrelief/geometry.h"

namespace basrelief {

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// Times one stage and tells the progress callback where it starts and ends.
class Stage {
 public:
  Stage(const ReliefOptions& options, std::string name)
      : progress_(options.progress), name_(std::move(name)), start_(Clock::now()) {
    if (progress_) progress_(name_, 0.0);
  }
  double done() {
    if (progress_) progress_(name_, 1.0);
    return seconds_since(start_);
  }

 private:
  const ProgressCallback& progress_;
  std::string name_;
  Clock::time_point start_;
};

void require(bool ok, const std::string& message, const char* parameter) {
  if (!ok) throw InvalidInputError(message, parameter);
}

bool finite_non_negative(double v) { return std::isfinite(v) && v >= 0; }

GridMeshOptions grid_options(const ReliefOptions& options, bool cutout) {
  GridMeshOptions grid;
  grid.cutout = cutout;
  grid.diagonal = options.diagonal;
  return grid;
}

AdaptiveMeshOptions adaptive_options(const ReliefOptions& options) {
  AdaptiveMeshOptions adaptive;
  adaptive.density_scale = kDefaultDensityScale * options.density_scale;
  adaptive.cvt_iterations = options.cvt_iterations;
  adaptive.seed = options.seed;
  adaptive.cutout = options.cutout;
  // The energy after the last iteration only goes into the report (the CLI's --report).
  adaptive.final_cvt_energy = options.measure_appearance;
  adaptive.progress = options.progress;
  return adaptive;
}

void require_foreground(const NormalImage& image) {
  if (image.width < 2 || image.height < 2)
    throw InvalidInputError("the image must be at least 2 x 2 pixels");
  if (image.normals.size() != image.pixel_count() || image.foreground.size() != image.pixel_count())
    throw InvalidInputError("the image's normals or mask do not match its size");
  if (std::find(image.foreground.begin(), image.foreground.end(), 1) == image.foreground.end())
    throw InvalidInputError("the image has no foreground pixels");
}

// Features and distances: shared by every adaptive level.
struct FeatureField {
  FeatureMap features;
  std::vector<float> distance;
};

FeatureField feature_field(const NormalImage& image, const ReliefOptions& options,
                           StageTimes& seconds) {
  FeatureField field;
  Stage features(options, "features");
  field.features = detect_features(image, options.features);
  seconds.emplace_back("features", features.done());
  Stage distance(options, "distance");
  field.distance = feature_distance(field.features);
  seconds.emplace_back("distance", distance.done());
  return field;
}

// The adaptive mesh of one level, under the triangle budget if there is one. `last`: no level
// follows, so the distances are freed once the density is made (4 bytes a pixel less at the
// meshing's peak).
PlanarMesh adaptive_level_mesh(const NormalImage& image, const ReliefOptions& options,
                               FeatureField& field, const DensityLevel& density, ReliefLevel& level,
                               bool last) {
  level.name = density.name;
  level.k = density.k;
  std::vector<float> rho = density_from_distance(field.distance, density.k);
  if (last) std::vector<float>().swap(field.distance);
  Stage resample(options, "resample");
  const AdaptiveMeshOptions adaptive = adaptive_options(options);
  PlanarMesh planar;
  if (options.triangles > 0) {
    planar = adaptive_mesh_with_facets(image, rho, adaptive, options.triangles, &level.adaptive,
                                       &level.resample_rounds, &level.density_scale);
  } else {
    // Without keep_density the density is given away, and freed before the triangulation.
    planar = options.keep_density ? adaptive_mesh(image, rho, adaptive, &level.adaptive)
                                  : adaptive_mesh(image, std::move(rho), adaptive, &level.adaptive);
    level.resample_rounds = 1;
    level.density_scale = adaptive.density_scale;
  }
  level.seconds.emplace_back("resample", resample.done());
  const double got = static_cast<double>(planar.triangles.rows()),
               target = static_cast<double>(options.triangles);
  if (options.triangles > 0 && std::abs(got - target) > 0.05 * target)
    level.warnings.push_back("asked for " + std::to_string(options.triangles) + " triangles, got " +
                             std::to_string(planar.triangles.rows()) +
                             (got > target
                                  ? ": the outline's anchored vertices alone need about that many"
                                  : ": the density cannot place more sites than there are pixels"));
  level.seconds.emplace_back("seeding", level.adaptive.seconds_seeding);
  level.seconds.emplace_back("cvt", level.adaptive.seconds_cvt);
  level.seconds.emplace_back("delaunay", level.adaptive.seconds_delaunay);
  if (options.keep_density) level.density = std::move(rho);
  return planar;
}

// Assembles and factorises the blending system of a mesh.
BlendingSolver factor(const PlanarMesh& planar, const ReliefOptions& options) {
  return BlendingSolver(planar, options.params);
}

// The facets' target slopes. `image` is given for adaptive meshes only: on the pixel grid
// FacetTarget::Pixels is the vertex average exactly, and cheaper so.
Points2 target_slopes(const PlanarMesh& planar, const ReliefOptions& options,
                      const NormalImage* image) {
  return image && options.params.facet_target == FacetTarget::Pixels
             ? facet_target_slopes(planar, *image, options.params.max_slope)
             : facet_target_slopes(planar, options.params.max_slope);
}

// Adaptive meshes with fewer vertices get their facets' targets beside the factorisation (see
// make_relief); about BlendingSolver's kAlgebraicAbove unknowns, with the background's vertices.
constexpr Eigen::Index kBesideFactorisationBelow = 350000;

// Runs a and b at once when two threads are allowed, else one after the other; the first
// exception thrown is rethrown here. The calling thread runs `a`: glibc gives each thread a heap
// arena of its own, and what a worker allocates and frees there is not reused by the calling
// thread's later allocations (measured: 200 MB more at 4096 px when a worker built the solver).
template <class A, class B>
void run_both(A&& a, B&& b) {
  std::exception_ptr thrown[2];
  auto run = [&](int k) {
    try {
      if (k == 0)
        a();
      else
        b();
    } catch (...) {
      thrown[k] = std::current_exception();
    }
  };
#pragma omp parallel num_threads(2) if (omp_get_max_threads() >= 2)
  {
    if (omp_get_num_threads() < 2) {
      run(0);
      run(1);
    } else {
      run(omp_get_thread_num() == 0 ? 0 : 1);
    }
  }
  for (const std::exception_ptr& e : thrown)
    if (e) std::rethrow_exception(e);
}

// Target slopes, one solve; heights and figures into the level. `image`: as target_slopes.
Eigen::VectorXd solve_heights(BlendingSolver& solver, const PlanarMesh& planar,
                              const ReliefOptions& options, ReliefLevel& level,
                              const NormalImage* image = nullptr,
                              const Points2* precomputed = nullptr) {
  Stage solve(options, "solve");
  Eigen::VectorXd heights = precomputed
                                ? solver.solve(*precomputed, options.params.delta, options.progress)
                                : solver.solve(target_slopes(planar, options, image),
                                               options.params.delta, options.progress);
  solve.done();
  level.solve = solver.report();
  return heights;
}

// The full-resolution solve, from the image without the grid mesh (reconstruct_grid_heights:
// the same heights, in a third of the memory). Heights by pixel index.
// `normals_read`: called once the solve no longer reads the normals.
Eigen::VectorXd solve_full_resolution(const NormalImage& image, const ReliefOptions& options,
                                      const GridMeshOptions& grid, ReliefLevel& level,
                                      const std::function<void()>& normals_read = {}) {
  Stage solve(options, "solve");
  Eigen::VectorXd heights = reconstruct_grid_heights(image, options.params, grid, &level.solve,
                                                     options.progress, normals_read);
  solve.done();
  return heights;
}

// Heights of a planar mesh's vertices, which sit at pixel centres, from heights on the grid.
Eigen::VectorXd heights_at_vertices(const PlanarMesh& planar, const Eigen::VectorXd& grid,
                                    int width, int height) {
  Eigen::VectorXd z(planar.vertices.rows());
  for (Eigen::Index v = 0; v < planar.vertices.rows(); ++v) {
    const int c = static_cast<int>(std::floor(planar.vertices(v, 0)));
    const int r = static_cast<int>(std::floor(height - planar.vertices(v, 1)));
    z[v] = grid[static_cast<Eigen::Index>(r) * width + c];
  }
  return z;
}

void record_solver_times(ReliefLevel& level) {
  level.seconds.emplace_back("assemble", level.solve.assemble_seconds);
  level.seconds.emplace_back("factor", level.solve.factor_seconds);
  level.seconds.emplace_back("solve", level.solve.solve_seconds);
}

// Error mode: a triangle budget that leaves a larger error than this fraction of the height gets a
// warning (the paper's adaptive mesh at k = 5/9 stays within about 6%).
constexpr double kBudgetWarningFraction = 0.1;

// Error mode: the smallest mesh of the full-resolution heights for the bound or budget. The
// bound is in output height units, so it is converted with the scale the output will get; on a
// cut-out with a width in mm that scale depends on the mesh's own extent, which is only known
// after meshing: mesh again with the corrected bound until the scale agrees.
// `depth`: the normals of the planar mesh's vertices come from it (the image has only the mask).
void error_level_mesh(const NormalImage& image, const ReliefOptions& options,
                      const Eigen::VectorXd& full_heights, ReliefLevel& level,
                      const DepthImage* depth = nullptr) {
  const std::span<const double> heights(full_heights.data(),
                                        static_cast<std::size_t>(full_heights.size()));
  const double top = full_heights.maxCoeff();
  const double range = std::max(1e-12, full_heights.maxCoeff() - full_heights.minCoeff());
  ErrorMeshOptions mesh_options;
  mesh_options.cutout = options.cutout;
  mesh_options.max_triangles = options.triangles;
  mesh_options.triangulation = options.triangulation;
  mesh_options.progress = options.progress;
  double x_extent = image.width - 1.0;
  Stage stage(options, "error mesh");
  ReliefMesh relief;
  ErrorMeshReport meshed;
  for (int round = 1;; ++round) {
    const double z_scale = output_z_scale(options.scale, top, x_extent);
    double bound = 0;
    if (options.max_error > 0) bound = options.max_error / z_scale;
    if (options.max_error_fraction > 0)
      bound = bound > 0 ? std::min(bound, options.max_error_fraction * range)
                        : options.max_error_fraction * range;
    mesh_options.max_error = bound;
    relief = error_driven_mesh(heights, image.width, image.height, mesh_options, &meshed,
                               &image.foreground);
    level.resample_rounds = round;
    const double extent = relief.vertices.col(0).maxCoeff() - relief.vertices.col(0).minCoeff();
    if (extent == x_extent || options.max_error <= 0 || options.scale.height > 0 ||
        !(options.scale.width_mm > 0) || round == 4)
      break;
    x_extent = extent;
  }
  level.seconds.emplace_back("mesh", stage.done());
  level.error_mesh.requested_px = mesh_options.max_error;
  level.error_mesh.triangle_budget = mesh_options.max_triangles;
  level.error_mesh.insertions = meshed.insertions;
  level.error_mesh.pieces = meshed.pieces;
  level.error_mesh.triangulation = options.triangulation;
  level.error_mesh.max_error_px = meshed.max_error;
  level.error_mesh.height_range_px = range;
  // A budget below what the relief needs is met, and said: the mesh is the budget's best, but far
  // from the relief (the user asked for a count; they should know what it cost).
  const bool budget_stopped = options.triangles > 0 && meshed.max_error > mesh_options.max_error;
  if (budget_stopped && meshed.max_error > kBudgetWarningFraction * range) {
    char text[512];
    std::snprintf(text, sizeof text,
                  "a budget of %zu triangles leaves a largest height error of %.3g %s, %.0f%% of "
                  "the relief's height (more triangles, or a bound on the error, get closer)",
                  options.triangles,
                  meshed.max_error * output_z_scale(options.scale, top, x_extent),
                  options.scale.width_mm > 0 ? "mm" : "px", 100.0 * meshed.max_error / range);
    level.warnings.emplace_back(text);
  }
  level.heights = relief.vertices.col(2);
  if (!depth) {
    level.planar = planar_mesh_of(relief, image);
    return;
  }
  // Vertices sit at pixel centres, where sample_normal is the pixel's normal.
  PlanarMesh& planar = level.planar;
  planar.vertices = relief.vertices.leftCols<2>();
  planar.triangles = relief.triangles;
  planar.normals.resize(relief.vertices.rows(), 3);
  planar.fixed.resize(static_cast<std::size_t>(relief.vertices.rows()));
  for (Eigen::Index v = 0; v < relief.vertices.rows(); ++v) {
    const int c = static_cast<int>(std::floor(relief.vertices(v, 0))),
              r = static_cast<int>(std::floor(image.height - relief.vertices(v, 1)));
    planar.fixed[static_cast<std::size_t>(v)] = image.foreground[image.index(c, r)] ? 0 : 1;
    planar.normals.row(v) = depth_normal_at(*depth, c, r).cast<double>().transpose();
  }
}

// The last look before a mesh leaves the library: what was asked for is what is there. A
// failure here is a bug of ours, not bad input (std::logic_error; the CLI's exit 1).
void check_written_relief(const ReliefMesh& relief, const ReliefOptions& options,
                          const ReliefLevel& level) {
  auto fail = [](const std::string& what) {
    throw std::logic_error("the relief to be written " + what);
  };
  if (!relief.vertices.allFinite()) fail("has non-finite coordinates");
  const double extent = relief.vertices.col(0).maxCoeff() - relief.vertices.col(0).minCoeff();
  if (options.scale.width_mm > 0 &&
      std::abs(extent - options.scale.width_mm) > 1e-9 * options.scale.width_mm)
    fail("is " + std::to_string(extent) + " mm wide, not " +
         std::to_string(options.scale.width_mm));
  if (options.scale.height > 0 &&
      std::abs(level.z_max - options.scale.height) > 1e-9 * options.scale.height)
    fail("is " + std::to_string(level.z_max) + " high, not " +
         std::to_string(options.scale.height));
  if (options.solid) {
    if (!count_edge_uses(relief.triangles).closed_manifold())
      fail("is not a closed, consistently oriented solid");
    if (!(signed_volume(relief) > 0)) fail("is a solid turned inside out");
  }
}

// Output units, solid and sizes of a level whose planar mesh and heights are set.
void finish_level(const NormalImage& image, const ReliefOptions& options,
                  const GridFacetCount& full_count, const std::vector<double>* full_heights,
                  ReliefLevel& level) {
  const std::size_t object_facets = count_object_facets(level.planar);
  ReliefMesh relief = options.keep_planar_mesh ? lift(level.planar, level.heights)
                                               : lift(std::move(level.planar), level.heights);
  if (options.measure_appearance) {
    const auto appearance_start = Clock::now();
    level.appearance = appearance_error(relief, image, AppearanceOptions{.keep_field = false});
    level.seconds.emplace_back("appearance", seconds_since(appearance_start));
  }
  if (full_heights) {
    const auto compare_start = Clock::now();
    level.error_vs_full =
        height_error(relief, *full_heights, image.foreground, image.width, image.height);
    level.seconds.emplace_back("compare", seconds_since(compare_start));
  }
  const double top = level.heights.size() ? level.heights.maxCoeff() : 0.0;
  const double x_extent = relief.vertices.col(0).maxCoeff() - relief.vertices.col(0).minCoeff();
  level.xy_scale = apply_output_scale(relief, options.scale);
  if (!relief.vertices.allFinite())
    throw InvalidInputError("the scaled relief has coordinates too large to represent",
                            options.scale.height > 0 ? "scale.height" : "scale.width_mm");
  level.z_scale = output_z_scale(options.scale, top, x_extent);
  level.units = options.scale.width_mm > 0 ? "mm" : "px";
  level.z_min = relief.vertices.col(2).minCoeff();
  level.z_max = relief.vertices.col(2).maxCoeff();

  MeshStats& stats = level.stats;
  stats.vertices = static_cast<std::size_t>(relief.vertices.rows());
  stats.facets = static_cast<std::size_t>(relief.triangles.rows());
  stats.object_facets = object_facets;
  stats.full_facets = full_count.facets;
  stats.full_object_facets = full_count.object_facets;
  stats.facet_ratio = static_cast<double>(stats.facets) / static_cast<double>(full_count.facets);
  stats.object_facet_ratio =
      static_cast<double>(stats.object_facets) / static_cast<double>(full_count.object_facets);
  if (options.solid) {
    Stage solid(options, "solid");
    // Default base: a twentieth of the width, enough to hold a plaque together.
    const double width = relief.vertices.col(0).maxCoeff() - relief.vertices.col(0).minCoeff();
    relief = make_solid(relief, options.base > 0 ? options.base : 0.05 * width);
    stats.solid_vertices = static_cast<std::size_t>(relief.vertices.rows());
    stats.solid_facets = static_cast<std::size_t>(relief.triangles.rows());
    level.seconds.emplace_back("solid", solid.done());
  }
  const auto check_start = Clock::now();
  check_written_relief(relief, options, level);
  level.offset = origin_offset(relief, options.origin);
  relief.vertices.rowwise() += level.offset.transpose();
  level.seconds.emplace_back("check", seconds_since(check_start));
  level.relief = std::move(relief);
}

HeightError zero_error(const Eigen::VectorXd& heights, const NormalImage& image) {
  HeightError e;
  if (heights.size()) e.reference_range = heights.maxCoeff() - heights.minCoeff();
  e.pixels = static_cast<std::size_t>(
      std::count(image.foreground.begin(), image.foreground.end(), std::uint8_t{1}));
  return e;
}

}  // namespace

MeshMode parse_mesh_mode(const std::string& text) {
  if (text == "adaptive") return MeshMode::Adaptive;
  if (text == "full") return MeshMode::Full;
  if (text == "error") return MeshMode::Error;
  throw InvalidInputError("a mesh mode is adaptive, full or error, not '" + text + "'", "mesh");
}

Energy parse_energy(const std::string& text) {
  if (text == "gradient") return Energy::Gradient;
  if (text == "paper") return Energy::Paper;
  throw InvalidInputError("an energy is gradient or paper, not '" + text + "'", "params.energy");
}

double write_heightmap(std::ostream& out, const ReliefLevel& level, int width, int height) {
  return write_heightmap(out, lift(level.planar, level.heights), width, height,
                         {level.z_scale, level.units, level.offset.z()});
}

void apply_front_end_defaults(ReliefOptions& options, bool millimetres) {
  if (options.mesh == MeshMode::Error && options.triangles == 0 && options.max_error == 0 &&
      options.max_error_fraction == 0)
    options.max_error_fraction = kDefaultMaxErrorFraction;
  if (millimetres && options.scale.width_mm == 0) options.scale.width_mm = kDefaultWidthMm;
}

DensityLevel parse_density_level(const std::string& text) {
  DensityLevel level;
  try {
    level.k = parse_fraction(text);
  } catch (const InvalidInputError& e) {
    throw InvalidInputError(e.what(), "levels");
  }
  if (!finite_non_negative(level.k))
    throw InvalidInputError("a density exponent k must be a number >= 0, not '" + text + "'",
                            "levels");
  level.name = text;
  std::replace(level.name.begin(), level.name.end(), '/', '_');
  return level;
}

void validate(const ReliefOptions& o) {
  const ReliefParams& p = o.params;
  require(finite_non_negative(p.beta), "beta must be a number >= 0", "beta");
  require(std::isfinite(p.delta) && std::abs(p.delta) < 1e12, "delta must be a finite number",
          "delta");
  require(std::isfinite(p.max_slope) && p.max_slope > 0, "the largest slope must be > 0",
          "max_slope");
  require(std::isfinite(o.density_scale) && o.density_scale > 0, "the density scale must be > 0",
          "density_scale");
  require(o.cvt_iterations >= 0, "the number of Lloyd iterations must be >= 0", "cvt_iterations");
  if (o.mesh == MeshMode::Adaptive) {
    require(!o.levels.empty(), "at least one density level is needed", "levels");
    for (const DensityLevel& level : o.levels)
      require(finite_non_negative(level.k), "a density exponent k must be a number >= 0", "levels");
  }
  require(o.triangles == 0 || o.triangles >= 2, "a mesh needs at least 2 triangles", "triangles");
  require(!(o.mesh == MeshMode::Full && o.triangles > 0),
          "a triangle budget needs the adaptive or the error-driven mesh", "triangles");
  require(finite_non_negative(o.max_error), "the error bound must be a number >= 0", "max_error");
  require(finite_non_negative(o.max_error_fraction), "the error bound must be a number >= 0",
          "max_error");
  const bool bound = o.max_error > 0 || o.max_error_fraction > 0;
  require(o.mesh == MeshMode::Error || !bound, "an error bound needs the error-driven mesh",
          "max_error");
  require(o.mesh != MeshMode::Error || bound || o.triangles > 0,
          "the error-driven mesh needs an error bound or a triangle budget", "max_error");
  // Sizes beyond 1e9 (a thousand kilometres in mm) only overflow the output's floats.
  require(finite_non_negative(o.scale.height) && o.scale.height < 1e9,
          "the relief height must be a number > 0 and < 1e9", "scale.height");
  require(finite_non_negative(o.scale.width_mm) && o.scale.width_mm < 1e9,
          "the width must be a number > 0 and < 1e9", "scale.width_mm");
  require(finite_non_negative(o.base) && o.base < 1e9, "the base must be a number > 0 and < 1e9",
          "base");
  const FeatureOptions& f = o.features;
  // Negative thresholds mean automatic; NaN would silently disable the hysteresis.
  require(std::isfinite(f.canny_low), "the low Canny threshold must be a number", "canny_low");
  require(std::isfinite(f.canny_high), "the high Canny threshold must be a number", "canny_high");
  require(f.canny_low < 0 || f.canny_high < 0 || f.canny_low <= f.canny_high,
          "the low Canny threshold must not exceed the high one", "canny_low");
  require(o.solid || o.base == 0, "a base thickness needs a solid", "base");
  validate(o.depth_filter);
  if (o.method == Method::Weyrich2007) validate(o.weyrich);
  if (o.method == Method::Sun2009) validate(o.sun);
  if (o.method == Method::Schuller2014) validate(o.schuller);
  if (o.method == Method::Ji2014) validate(o.ji);
  require(o.method == Method::Paper || o.mesh != MeshMode::Adaptive,
          std::string("the adaptive mesh needs the paper's method, which solves for heights on the "
                      "mesh; ") +
              method_name(o.method) +
              " gives heights on the pixel grid: use the full or the error-driven mesh",
          "mesh");
}

// A budget the image cannot give is refused instead of silently missed: the pixel grid (with the
// same cutout) is the finest mesh any mode makes.
void require_reachable_budget(const NormalImage& image, const ReliefOptions& options) {
  if (options.triangles == 0) return;
  GridMeshOptions counted;
  counted.cutout = options.cutout;
  const std::size_t most = count_grid_facets(image, counted).facets;
  if (options.triangles > most)
    throw InvalidInputError("a budget of " + std::to_string(options.triangles) +
                                " triangles is more than the " + std::to_string(image.width) +
                                " x " + std::to_string(image.height) + " image's pixel grid has (" +
                                std::to_string(most) + ")",
                            "triangles");
}

namespace {

// Ji2014: heights on the pixel grid from the normals, meshed like the depth methods' heights.
ReliefResult ji2014_relief(const NormalImage& image, const ReliefOptions& options) {
  ReliefResult result;
  result.width = image.width;
  result.height = image.height;
  result.method = options.method;
  result.mesh = options.mesh;
  ReliefLevel level;
  Stage method_stage(options, "ji2014");
  const Eigen::VectorXd grid_heights = ji2014(image, options.ji, &level.solve);
  level.seconds.emplace_back("ji2014", method_stage.done());
  record_solver_times(level);
  const GridFacetCount count = count_grid_facets(image, grid_options(options, options.cutout));
  std::vector<double> reference;
  if (options.mesh == MeshMode::Full) {
    Stage mesh(options, "mesh");
    level.planar = full_grid_mesh(image, grid_options(options, options.cutout));
    level.heights.resize(level.planar.vertices.rows());
    for (Eigen::Index v = 0; v < level.planar.vertices.rows(); ++v) {
      const auto c = static_cast<Eigen::Index>(std::floor(level.planar.vertices(v, 0)));
      const auto r =
          static_cast<Eigen::Index>(std::floor(image.height - level.planar.vertices(v, 1)));
      level.heights[v] = grid_heights[r * image.width + c];
    }
    level.seconds.emplace_back("mesh", mesh.done());
    level.error_vs_full = zero_error(level.heights, image);
  } else {
    error_level_mesh(image, options, grid_heights, level);
    if (options.compare_with_full || options.measure_appearance)
      reference.assign(grid_heights.data(), grid_heights.data() + grid_heights.size());
  }
  finish_level(image, options, count, reference.empty() ? nullptr : &reference, level);
  result.levels.push_back(std::move(level));
  return result;
}

}  // namespace

void validate(const ReliefOptions& options, const NormalImage& image) {
  validate(options);
  require_reachable_budget(image, options);
}

void validate(const ReliefOptions& options, const DepthImage& depth) {
  validate(options);
  if (options.triangles == 0) return;
  // The pixel grid depends on the size and the foreground only.
  NormalImage grid;
  grid.width = depth.width;
  grid.height = depth.height;
  grid.foreground = depth.foreground;
  grid.normals.assign(depth.foreground.size(), Eigen::Vector3f::UnitZ());
  require_reachable_budget(grid, options);
}

std::size_t estimate_peak_bytes(int width, int height, const ReliefOptions& options,
                                std::optional<std::size_t> object_pixels) {
  if (width < 1 || height < 1) throw InvalidInputError("the image size must be at least 1 x 1");
  const double pixels = static_cast<double>(width) * static_cast<double>(height);
  const double object = object_pixels ? static_cast<double>(*object_pixels) : pixels;
  if (object > pixels) throw InvalidInputError("more object pixels than pixels");
  // Bytes per pixel and per object pixel (an unknown of the full-resolution system), from what
  // each stage holds (measured with heaptrack on the armadillo at 1024 px: see the commit).
  // The full-resolution solve: the image (12, unless given away), the pixel-to-unknown map (4);
  // per unknown the matrix (7 entries of 5 bytes, coded, and the row starts), the multigrid
  // hierarchy (about 130: P, P^T, the coarse operators), CG's four vectors and the unknown's
  // pixel and area (about 47).
  const double solve = 16 * pixels + 215 * object;
  // The image (12), the heights (8) and the relief (48), with the grid mesh without normals (41)
  // when it is kept, else its vertices while the relief is made (16); a solid adds its copy of
  // the relief and the walls.
  // With measure_appearance (the CLI's --report) the metric's per-pixel fields come on top of
  // the result (measured +41 B/px at 4096 px).
  const double appearance = options.measure_appearance ? 48 * pixels : 0.0;
  const double full_result =
      ((options.keep_planar_mesh ? 109 : 84) + (options.solid ? 60 : 0)) * pixels + appearance;
  // Error mode after the solve: the image, the heights twice (the solve's and the metrics'
  // reference) and the error mesher's per-pixel state.
  const double error_mesh = (12 + 16 + 40) * pixels + appearance;
  double bytes = 0;
  switch (options.mesh) {
    case MeshMode::Full:
      bytes = std::max(solve, full_result);
      break;
    case MeshMode::Error:
      bytes = std::max(solve, error_mesh);
      break;
    case MeshMode::Adaptive:
      // Features, distances, density and the CVT per pixel (measured 88 B/px at 4096 px before
      // issue 14), plus the full-resolution reference when it is compared.
      bytes = 100 * pixels + appearance + (options.compare_with_full ? solve : 0.0);
      break;
  }
  constexpr double kFixed = 64.0 * (1 << 20);  // libraries, buffers, small levels
  return static_cast<std::size_t>(bytes + kFixed);
}

namespace {

// `spent_normals`: the caller's image's normals, when the caller gave the image away (the
// NormalImage&& overload): freed once no stage needs them.
ReliefResult relief_of_normals(const NormalImage& image, const ReliefOptions& options,
                               std::vector<Eigen::Vector3f>* spent_normals) {
  validate(options);
  if (options.method == Method::Ji2014) {
    require_foreground(image);
    require_reachable_budget(image, options);
    return ji2014_relief(image, options);
  }
  if (options.method != Method::Paper)
    throw InvalidInputError(
        std::string(method_name(options.method)) + " works on a depth image, not a normal image",
        "method");
  require_foreground(image);
  require_reachable_budget(image, options);
  ReliefResult result;
  result.width = image.width;
  result.height = image.height;
  result.mesh = options.mesh;

  if (options.mesh == MeshMode::Full) {
    ReliefLevel level;
    // Solved before the mesh is built, so that the two are never held at once.
    const GridMeshOptions grid = grid_options(options, options.cutout);
    // Given away, the normals are freed before the multigrid's set-up, the solve's peak, which
    // they would raise by 12 bytes a pixel.
    Eigen::VectorXd pixel_heights = solve_full_resolution(image, options, grid, level, [&] {
      if (spent_normals && !options.measure_appearance)
        std::vector<Eigen::Vector3f>().swap(*spent_normals);
    });
    Stage mesh(options, "mesh");
    GridMeshOptions without_normals = grid;
    without_normals.normals = false;  // the image's own: a fifth of the result's memory
    level.planar = full_grid_mesh(image, without_normals);
    level.seconds.emplace_back("mesh", mesh.done());
    // The plaque's vertex i is pixel i: its heights are the pixels' as they are. Copied, not
    // moved: the solve's last allocation sits on top of the heap, and freeing it lets the
    // mesh's arrays reuse the solve's memory (moved, the peak grew by 17 MB at 1024 px).
    if (grid.cutout)
      level.heights = heights_at_vertices(level.planar, pixel_heights, image.width, image.height);
    else
      level.heights = pixel_heights;
    pixel_heights = Eigen::VectorXd();
    record_solver_times(level);
    level.error_vs_full = zero_error(level.heights, image);
    finish_level(image, options, count_grid_facets(image, grid_options(options, options.cutout)),
                 nullptr, level);
    result.levels.push_back(std::move(level));
    return result;
  }

  if (options.mesh == MeshMode::Error) {
    ReliefLevel level;
    Stage full(options, "full-resolution solve");
    // The plaque's grid: its vertex i is pixel i.
    Eigen::VectorXd full_heights =
        solve_full_resolution(image, options, grid_options(options, false), level);
    level.seconds.emplace_back("full_solve", full.done());
    record_solver_times(level);
    error_level_mesh(image, options, full_heights, level);
    const std::vector<double> reference(full_heights.data(),
                                        full_heights.data() + full_heights.size());
    full_heights = Eigen::VectorXd();
    finish_level(image, options, count_grid_facets(image, grid_options(options, options.cutout)),
                 &reference, level);
    result.levels.push_back(std::move(level));
    return result;
  }

  // Adaptive: features and distances once, then one mesh per level of detail.
  FeatureField field = feature_field(image, options, result.seconds);
  std::vector<double> reference;
  if (options.compare_with_full) {
    // The plaque's full grid, whatever the cutout: the reference the metrics compare with.
    Stage full(options, "full-resolution reference");
    // Straight from the pixels: the plaque's grid mesh's heights, bit for bit, in a third of
    // the memory.
    const Eigen::VectorXd z =
        reconstruct_grid_heights(image, options.params, grid_options(options, false));
    reference.assign(z.data(), z.data() + z.size());
    result.seconds.emplace_back("full_reference", full.done());
  }
  // Facet ratios compare with the grid of the same cutout (the grid's own diagonal split does
  // not change its count).
  GridMeshOptions counted;
  counted.cutout = options.cutout;
  const GridFacetCount full_count = count_grid_facets(image, counted);
  for (const DensityLevel& density : options.levels) {
    ReliefLevel level;
    level.planar = adaptive_level_mesh(image, options, field, density, level,
                                       &density == &options.levels.back());
    // The facets' targets need only the mesh and the image: one thread computes them while the
    // other assembles and factorises, whose ordering and factorisation are serial (measured at
    // 1024 px: targets 0.09 s on one core, factorisation 0.17 s).
    // The solver keeps no copy of the mesh, and the slopes are freed once the right-hand side
    // is assembled: 6 and 4 bytes a pixel at the solve's peak (4096 px).
    // Large meshes (about where Auto turns from LDL^T to AMG, whose set-up runs on both threads)
    // get their slopes after the set-up instead, whose peak they would raise by 5 bytes a pixel.
    std::optional<BlendingSolver> solver;
    Points2 slopes;
    auto build = [&] {
      solver.emplace(level.planar, options.params, BlendingSolver::WithoutMeshCopy{});
    };
    auto targets = [&] { slopes = target_slopes(level.planar, options, &image); };
    // After the last level's targets the normals are needed only to measure the appearance. Given
    // away, they are freed before the solver's set-up, whose peak they would otherwise raise by
    // 12 bytes a pixel (the set-up's peak is the run's at 4096 px: 622 -> 450 MB of heap).
    const bool spend_normals =
        spent_normals && &density == &options.levels.back() && !options.measure_appearance;
    auto spend = [&] {
      if (spend_normals) std::vector<Eigen::Vector3f>().swap(*spent_normals);
    };
    if (level.planar.vertices.rows() < kBesideFactorisationBelow) {
      run_both(build, targets);
      spend();
    } else if (spend_normals) {
      targets();
      spend();
      build();
    } else {
      build();
      targets();
    }
    {
      Stage solve(options, "solve");
      level.heights =
          solver->solve(level.planar, std::move(slopes), options.params.delta, options.progress);
      solve.done();
      level.solve = solver->report();
    }
    solver.reset();
    record_solver_times(level);
    finish_level(image, options, full_count, reference.empty() ? nullptr : &reference, level);
    if (options.levels.size() == 1) level.name.clear();
    result.levels.push_back(std::move(level));
  }
  result.features = std::move(field.features);
  return result;
}

}  // namespace

ReliefResult make_relief(const NormalImage& image, const ReliefOptions& options) {
  return relief_of_normals(image, options, nullptr);
}

ReliefResult make_relief(NormalImage&& image, const ReliefOptions& options) {
  return relief_of_normals(image, options, &image.normals);
}

// ---------------------------------------------------------------------------------------------
// Depth images: a method's heights on the pixel grid, meshed like the full-resolution relief.

namespace {

void mesh_grid_heights(const NormalImage& image, const ReliefOptions& options,
                       const Eigen::VectorXd& grid_heights, ReliefLevel& level,
                       const DepthImage* vertex_normals_from);

}  // namespace

ReliefResult make_relief(const DepthImage& depth, const ReliefOptions& options) {
  validate(options);
  if (options.method == Method::Schuller2014)
    throw InvalidInputError(
        "schuller2014 deforms a 3D model: it needs the model, not a depth image", "method");
  if (depth.width < 2 || depth.height < 2)
    throw InvalidInputError("the depth image must be at least 2 x 2 pixels");
  if (depth.heights.size() != depth.pixel_count() || depth.foreground.size() != depth.pixel_count())
    throw InvalidInputError("the depth image's heights or mask do not match its size");
  if (std::find(depth.foreground.begin(), depth.foreground.end(), 1) == depth.foreground.end())
    throw InvalidInputError("the depth image has no foreground pixels");
  for (std::size_t i = 0; i < depth.pixel_count(); ++i)
    if (depth.foreground[i] && !std::isfinite(depth.heights[i]))
      throw InvalidInputError("the depth image's height at pixel " +
                              std::to_string(i % static_cast<std::size_t>(depth.width)) + ", " +
                              std::to_string(i / static_cast<std::size_t>(depth.width)) +
                              " is not finite");

  StageTimes shared;
  Stage filter_stage(options, "filter");
  // Without a filter the depth is used as it is (a copy costs 0.2 s at 4096 px).
  DepthImage filtered_copy;
  const bool filtering = options.depth_filter.blur_sigma != 0 || options.depth_filter.gamma != 1;
  if (filtering) filtered_copy = filter_depth(depth, options.depth_filter);
  const DepthImage& filtered = filtering ? filtered_copy : depth;
  // The normals the relief is measured against (appearance) and its planar mesh carries. The
  // error mesh without an appearance measure needs them only at its vertices: the image's mask
  // alone spares 12 bytes a pixel (170 MB at 4096 px) and a pass over them.
  const bool vertex_normals_only = options.method != Method::Paper &&
                                   options.method != Method::Ji2014 &&
                                   options.mesh == MeshMode::Error && !options.measure_appearance;
  NormalImage image;
  if (vertex_normals_only) {
    image.width = filtered.width;
    image.height = filtered.height;
    image.foreground = filtered.foreground;
  } else {
    image = normals_from_depth(filtered);
  }
  shared.emplace_back("filter", filter_stage.done());

  if (options.method == Method::Paper || options.method == Method::Ji2014) {
    ReliefOptions paper = options;
    ReliefResult result = make_relief(image, paper);
    result.seconds.insert(result.seconds.begin(), shared.begin(), shared.end());
    for (ReliefLevel& level : result.levels)
      level.warnings.push_back(
          std::string(options.method == Method::Paper ? "the paper's method" : "ji2014") +
          " ran on normals computed from the depth (central differences)");
    return result;
  }
  require_reachable_budget(image, options);

  ReliefResult result;
  result.width = depth.width;
  result.height = depth.height;
  result.method = options.method;
  result.mesh = options.mesh;
  result.seconds = shared;
  ReliefLevel level;
  const char* name = method_name(options.method);
  Stage method_stage(options, name);
  Eigen::VectorXd grid_heights;
  switch (options.method) {
    case Method::Direct:
      grid_heights = direct_heights(filtered);
      break;
    case Method::Weyrich2007:
      grid_heights = weyrich2007(filtered, options.weyrich, &level.solve);
      break;
    case Method::Sun2009:
      grid_heights = sun2009(filtered, options.sun);
      break;
    case Method::Paper:
    case Method::Schuller2014:  // refused above
    case Method::Ji2014:        // made from the normals above
      break;
  }
  level.seconds.emplace_back(name, method_stage.done());
  if (options.method == Method::Weyrich2007) record_solver_times(level);

  mesh_grid_heights(image, options, grid_heights, level, vertex_normals_only ? &filtered : nullptr);
  result.levels.push_back(std::move(level));
  return result;
}

namespace {

// Heights on the pixel grid (a depth method's), meshed in Full or Error mode and finished; the
// image gives the foreground, the planar mesh's normals and the appearance's reference; with
// vertex_normals_from (Error mode) the image is a mask only and the vertices' normals come from
// that depth.
void mesh_grid_heights(const NormalImage& image, const ReliefOptions& options,
                       const Eigen::VectorXd& grid_heights, ReliefLevel& level,
                       const DepthImage* vertex_normals_from) {
  const GridFacetCount count = count_grid_facets(image, grid_options(options, options.cutout));
  if (options.mesh == MeshMode::Full) {
    Stage mesh(options, "mesh");
    level.planar = full_grid_mesh(image, grid_options(options, options.cutout));
    level.heights = heights_at_vertices(level.planar, grid_heights, image.width, image.height);
    level.seconds.emplace_back("mesh", mesh.done());
    level.error_vs_full = zero_error(level.heights, image);
    finish_level(image, options, count, nullptr, level);
  } else {
    error_level_mesh(image, options, grid_heights, level, vertex_normals_from);
    // The error mesh states its largest error itself; the full comparison (RMS, p99, near the
    // outline) is a pass over every pixel (1.3 s at 4096 px), so it is made on request.
    std::vector<double> reference;
    if (options.compare_with_full || options.measure_appearance)
      reference.assign(grid_heights.data(), grid_heights.data() + grid_heights.size());
    finish_level(image, options, count, reference.empty() ? nullptr : &reference, level);
  }
}

}  // namespace

ReliefResult make_relief(const ReliefMesh& model, const RenderOptions& view,
                         const ReliefOptions& options) {
  validate(options);
  Stage render_stage(options, "render");
  const RenderedModel input = render_model(model, view);
  const double render_seconds = render_stage.done();
  if (std::find(input.image.foreground.begin(), input.image.foreground.end(), 1) ==
      input.image.foreground.end())
    throw InvalidInputError("the model is not in view", "view");
  if (options.method != Method::Schuller2014) {
    ReliefResult result = options.method == Method::Paper
                              ? make_relief(input.image, options)
                              : make_relief(depth_image_of(input), options);
    result.seconds.insert(result.seconds.begin(), {"render", render_seconds});
    return result;
  }

  ReliefResult result;
  result.method = options.method;
  result.mesh = options.mesh;
  result.seconds.emplace_back("render", render_seconds);
  Schuller2014Options schuller = options.schuller;
  // A requested output height sets the slab, so that the relief's proportions are the ones
  // asked for and the final rescale is (nearly) the identity.
  if (schuller.height == 0 && options.scale.height > 0) {
    const double xy_scale =
        options.scale.width_mm > 0 ? options.scale.width_mm / (input.image.width - 1.0) : 1.0;
    schuller.height = options.scale.height / xy_scale;
  }
  ReliefLevel level;
  Stage method_stage(options, "schuller2014");
  const Schuller2014Result deformed = schuller2014(model, view, schuller);
  level.seconds.emplace_back("schuller2014", method_stage.done());
  Stage again(options, "render deformed");
  const RenderedModel output = render_model(deformed.deformed, view);
  level.seconds.emplace_back("render_deformed", again.done());
  const DepthImage depth = depth_image_of(output);
  // The orthographic rays keep every vertex over its pixel, so the frames agree; a perspective
  // viewpoint moves vertices across the view and the deformed model is framed anew.
  if (output.image.width != input.image.width || output.image.height != input.image.height)
    throw InvalidInputError(
        "the deformed model's frame differs from the input's (a perspective viewpoint moves "
        "its outline); use the orthographic view (view distance 0) for a relief",
        "schuller.view_distance");
  // The appearance is measured against the input's normals; the foreground is the deformed
  // render's (the same pixels up to rounding at the outline).
  NormalImage image = input.image;
  const NormalImage own = normals_from_depth(depth);
  for (std::size_t i = 0; i < image.pixel_count(); ++i) {
    if (depth.foreground[i] && !input.image.foreground[i]) image.normals[i] = own.normals[i];
    image.foreground[i] = depth.foreground[i];
  }
  require_reachable_budget(image, options);
  result.width = image.width;
  result.height = image.height;
  Eigen::VectorXd grid_heights(static_cast<Eigen::Index>(depth.pixel_count()));
  for (std::size_t i = 0; i < depth.pixel_count(); ++i)
    grid_heights[static_cast<Eigen::Index>(i)] = depth.foreground[i] ? depth.heights[i] : 0.0;
  const AmsSolution& s = deformed.solution;
  level.solve.solver = s.polished ? "admm-cholmod+polish" : "admm-cholmod";
  level.solve.unknowns = static_cast<std::size_t>(s.lambda.size()) - 1;
  level.solve.iterations = s.iterations;
  level.solve.assemble_seconds = s.setup_seconds + deformed.visibility_seconds;
  level.solve.factor_seconds = s.factor_seconds;
  level.solve.solve_seconds = s.iterate_seconds;
  if (!s.converged && !s.polished)
    level.warnings.push_back("schuller2014: the QP solver stopped after " +
                             std::to_string(s.iterations) +
                             " iterations without meeting its tolerance");
  mesh_grid_heights(image, options, grid_heights, level, nullptr);
  result.levels.push_back(std::move(level));
  return result;
}

// ---------------------------------------------------------------------------------------------
// ReliefSession

struct ReliefSession::Impl {
  NormalImage image;
  ReliefOptions options;
  FeatureField field;     // Adaptive: of the image the mesh was built from
  PlanarMesh solve_mesh;  // the mesh the blending system is over
  std::optional<BlendingSolver> solver;
  std::vector<double> reference;  // Adaptive with compare_with_full; Error: the full heights
  GridFacetCount full_count;
  ReliefLevel level;
  Update update;
  // Adaptive with pixel targets: the facets' targets of the current image, kept so that an edit
  // recomputes only the facets it touches (update_facet_target_slopes); valid while the mesh,
  // the options and the image they were computed from stay.
  Points2 slopes;
  bool slopes_valid = false;
  // Columns [0], rows [1] changed since the slopes were computed ([col0, row0, col1, row1]).
  std::array<int, 4> dirty{0, 0, 0, 0};

  bool keeps_slopes() const {
    return options.mesh == MeshMode::Adaptive && options.params.facet_target == FacetTarget::Pixels;
  }

  // The mesh of the blending system, from the current image and options.
  void build_mesh() {
    level = ReliefLevel{};
    if (options.mesh == MeshMode::Adaptive) {
      StageTimes ignored;
      field = feature_field(image, options, ignored);
      solve_mesh = adaptive_level_mesh(image, options, field, options.levels.front(), level, true);
      level.name.clear();
      GridMeshOptions counted;
      counted.cutout = options.cutout;
      full_count = count_grid_facets(image, counted);
    } else {
      solve_mesh = full_grid_mesh(
          image, grid_options(options, options.mesh == MeshMode::Full && options.cutout));
      full_count = count_grid_facets(image, grid_options(options, options.cutout));
    }
    update.remeshed = true;
    slopes_valid = false;
  }

  void build_solver() {
    solver.reset();
    solver.emplace(factor(solve_mesh, options));
    update.refactored = true;
  }

  // Normals of the solve mesh's free vertices from the current image, as its builder sets them.
  void refresh_normals() {
    const bool grid = options.mesh != MeshMode::Adaptive;
    for (Eigen::Index v = 0; v < solve_mesh.vertices.rows(); ++v) {
      // The adaptive mesh gives background vertices (0, 0, 1); the grid its pixels' normals.
      if (!grid && solve_mesh.fixed[static_cast<std::size_t>(v)]) continue;
      const double x = solve_mesh.vertices(v, 0), y = solve_mesh.vertices(v, 1);
      if (grid) {
        const int c = static_cast<int>(x), r = static_cast<int>(image.height - y);
        solve_mesh.normals.row(v) = image.normals[image.index(c, r)].cast<double>().transpose();
      } else {
        solve_mesh.normals.row(v) = sample_normal(image, x, y).transpose();
      }
    }
  }

  void solve_and_finish() {
    const StageTimes mesh_times = level.seconds;
    ReliefLevel next;
    next.seconds = update.remeshed ? mesh_times : StageTimes{};
    next.adaptive = level.adaptive;
    next.k = level.k;
    next.density_scale = level.density_scale;
    next.resample_rounds = level.resample_rounds;
    const Points2* precomputed = nullptr;
    if (keeps_slopes()) {
      if (slopes_valid)
        update_facet_target_slopes(slopes, solve_mesh, image, options.params.max_slope, dirty[0],
                                   dirty[1], dirty[2], dirty[3]);
      else
        slopes = facet_target_slopes(solve_mesh, image, options.params.max_slope);
      slopes_valid = true;
      dirty = {0, 0, 0, 0};
      precomputed = &slopes;
    }
    const Eigen::VectorXd heights =
        solve_heights(*solver, solve_mesh, options, next,
                      options.mesh == MeshMode::Adaptive ? &image : nullptr, precomputed);
    record_solver_times(next);
    if (options.mesh == MeshMode::Error) {
      reference.assign(heights.data(), heights.data() + heights.size());
      error_level_mesh(image, options, heights, next);
    } else {
      next.planar = solve_mesh;
      next.heights = heights;
      if (options.mesh == MeshMode::Full) next.error_vs_full = zero_error(heights, image);
    }
    finish_level(image, options, full_count, reference.empty() ? nullptr : &reference, next);
    level = std::move(next);
  }

  void compute_reference() {
    reference.clear();
    if (options.mesh != MeshMode::Adaptive || !options.compare_with_full) return;
    const Eigen::VectorXd z =
        reconstruct_grid_heights(image, options.params, grid_options(options, false));
    reference.assign(z.data(), z.data() + z.size());
  }

  template <class Work>
  const ReliefLevel& run(Work&& work) {
    const auto start = Clock::now();
    update = Update{};
    work();
    update.seconds = seconds_since(start);
    return level;
  }
};

namespace {

// A session keeps the paper's blending system; the other methods would be silently replaced by it.
void require_session_method(const ReliefOptions& options) {
  if (options.method != Method::Paper)
    throw InvalidInputError(std::string("a relief session runs the paper's method, not ") +
                                method_name(options.method) + " (make_relief runs the others)",
                            "method");
}

}  // namespace

ReliefSession::ReliefSession(NormalImage image, ReliefOptions options)
    : impl_(std::make_unique<Impl>()) {
  validate(options);
  require_session_method(options);
  require_foreground(image);
  require_reachable_budget(image, options);
  Impl& m = *impl_;
  m.image = std::move(image);
  m.options = std::move(options);
  m.run([&] {
    m.build_mesh();
    m.build_solver();
    m.compute_reference();
    m.solve_and_finish();
  });
}

ReliefSession::~ReliefSession() = default;
ReliefSession::ReliefSession(ReliefSession&&) noexcept = default;
ReliefSession& ReliefSession::operator=(ReliefSession&&) noexcept = default;

const NormalImage& ReliefSession::image() const { return impl_->image; }
const ReliefOptions& ReliefSession::options() const { return impl_->options; }
const ReliefLevel& ReliefSession::level() const { return impl_->level; }
const ReliefSession::Update& ReliefSession::last_update() const { return impl_->update; }

const ReliefLevel& ReliefSession::set_normals(std::vector<Eigen::Vector3f> normals) {
  Impl& m = *impl_;
  if (normals.size() != m.image.pixel_count())
    throw InvalidInputError("expected " + std::to_string(m.image.pixel_count()) +
                            " normals (one per pixel), not " + std::to_string(normals.size()));
  // Used as given, as make_relief uses an image's normals: unit vectors, (0, 0, 1) on the
  // background (types.h); only what would poison the solve is refused.
  for (std::size_t i = 0; i < normals.size(); ++i)
    if (!normals[i].allFinite())
      throw InvalidInputError("normal " + std::to_string(i) + " is not finite");
  // The box of pixels whose normals change: only the facets that read them get new targets.
  int c0 = m.image.width, r0 = m.image.height, c1 = -1, r1 = -1;
  for (int r = 0; r < m.image.height; ++r)
    for (int c = 0; c < m.image.width; ++c) {
      const std::size_t i = m.image.index(c, r);
      if (normals[i] == m.image.normals[i]) continue;
      c0 = std::min(c0, c);
      c1 = std::max(c1, c);
      r0 = std::min(r0, r);
      r1 = std::max(r1, r);
    }
  if (c1 >= 0) {
    if (m.dirty[0] < m.dirty[2]) {
      c0 = std::min(c0, m.dirty[0]);
      r0 = std::min(r0, m.dirty[1]);
      c1 = std::max(c1, m.dirty[2] - 1);
      r1 = std::max(r1, m.dirty[3] - 1);
    }
    m.dirty = {c0, r0, c1 + 1, r1 + 1};
  }
  return m.run([&] {
    m.image.normals = std::move(normals);
    m.refresh_normals();
    m.compute_reference();
    m.solve_and_finish();
  });
}

const ReliefLevel& ReliefSession::set_image(NormalImage image) {
  Impl& m = *impl_;
  require_foreground(image);
  if (image.width != m.image.width || image.height != m.image.height ||
      image.foreground != m.image.foreground) {
    return m.run([&] {
      m.image = std::move(image);
      m.build_mesh();
      m.build_solver();
      m.compute_reference();
      m.solve_and_finish();
    });
  }
  return set_normals(std::move(image.normals));
}

const ReliefLevel& ReliefSession::set_options(ReliefOptions options) {
  validate(options);
  require_session_method(options);
  Impl& m = *impl_;
  const ReliefOptions& old = m.options;
  const bool remesh =
      options.mesh != old.mesh || options.cutout != old.cutout ||
      options.diagonal != old.diagonal || options.density_scale != old.density_scale ||
      options.cvt_iterations != old.cvt_iterations || options.seed != old.seed ||
      options.features.canny_low != old.features.canny_low ||
      options.features.canny_high != old.features.canny_high ||
      options.features.auto_low_percentile != old.features.auto_low_percentile ||
      options.features.auto_high_percentile != old.features.auto_high_percentile ||
      options.features.include_mask_boundary != old.features.include_mask_boundary ||
      options.levels.front().k != old.levels.front().k ||
      (options.mesh == MeshMode::Adaptive && options.triangles != old.triangles);
  const bool refactor = remesh || options.params.beta != old.params.beta ||
                        options.params.energy != old.params.energy ||
                        options.params.solver != old.params.solver ||
                        options.params.tolerance != old.params.tolerance ||
                        options.params.max_iterations != old.params.max_iterations;
  const bool new_reference = refactor || options.params.delta != old.params.delta ||
                             options.params.max_slope != old.params.max_slope ||
                             options.compare_with_full != old.compare_with_full;
  return m.run([&] {
    m.options = std::move(options);
    m.slopes_valid = false;
    if (remesh) m.build_mesh();
    if (refactor) m.build_solver();
    if (new_reference) m.compute_reference();
    m.solve_and_finish();
  });
}

const ReliefLevel& ReliefSession::remesh() {
  Impl& m = *impl_;
  return m.run([&] {
    m.build_mesh();
    m.build_solver();
    m.compute_reference();
    m.solve_and_finish();
  });
}

}  // namespace basrelief
