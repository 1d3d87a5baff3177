#pragma once
/// \file pipeline.h
/// The one place where the stages meet: a normal image in, one relief per level of detail out.
///
///     image -> [features -> distance -> density] -> planar mesh -> blending solve -> heights
///           -> [error-driven remeshing] -> output scale -> [solid] -> ReliefLevel
///     depth -> filters -> method (methods.h): heights on the pixel grid
///           -> [full grid | error-driven mesh] -> output scale -> [solid] -> ReliefLevel
///
/// make_relief() runs it once; ReliefSession keeps the planar mesh and the factorised blending
/// system so that edited normals or a new delta cost only a right-hand side and a solve (the
/// engine of a live editor). Both only compute: reading inputs and writing files stay with the
/// caller (io.h, export.h), so a command line, a server or a Python module drive the same code.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "basrelief/export.h"
#include "basrelief/features.h"
#include "basrelief/methods.h"
#include "basrelief/metrics.h"
#include "basrelief/reconstruct.h"
#include "basrelief/render.h"
#include "basrelief/sampling.h"
#include "basrelief/schuller2014.h"
#include "basrelief/types.h"

namespace basrelief {

/// How the image plane is meshed.
enum class MeshMode {
  /// The paper's feature-aware resampling: dense at features, sparse on flat ground (Sec. 3).
  Adaptive,
  /// A vertex at every pixel centre.
  Full,
  /// Solve at full resolution, then the smallest mesh of the solved relief within an error bound
  /// or a triangle budget (greedy insertion; see error_driven_mesh).
  Error,
};

/// One level of detail of the adaptive mesh: the density exponent k of rho = 1/d^k and the name
/// that tells its outputs apart (the CLI writes "relief-k5_9.stl" for name "5_9").
struct DensityLevel {
  double k = 5.0 / 9.0;
  std::string name = "5_9";
};

/// Parses "5/9", "0.5" or "1" into a level; the name is the text with '/' replaced by '_'.
/// \throw InvalidInputError (parameter "levels") if it is not a number >= 0.
DensityLevel parse_density_level(const std::string& text);

/// Parses "adaptive", "full" or "error".
/// \throw InvalidInputError (parameter "mesh") for anything else.
MeshMode parse_mesh_mode(const std::string& text);
/// (mesh_mode_name, report.h, gives the names back.)
/// Parses "gradient" or "paper" (the facet energy, reconstruct.h).
/// \throw InvalidInputError (parameter "params.energy") for anything else.
Energy parse_energy(const std::string& text);

/// The height error error-driven meshing stops at when it is given no bound (neither a triangle
/// budget nor an error), as a fraction of the relief's height range. Measured by `make paper`:
/// at the same facet count the error mesh lands 10-20 times closer to the full-resolution relief
/// than the adaptive mesh, in about the same time at 1024 px (the armadillo at 1024 px: 186k
/// triangles within 0.2% against adaptive k = 5/9's 277k with 6% max error).
inline constexpr double kDefaultMaxErrorFraction = 0.002;

/// Everything make_relief needs besides the image. Units: pixels unless said otherwise.
struct ReliefOptions {
  /// How heights are computed. Paper takes a normal image (or a depth image's normals); the
  /// others take a depth image (make_relief's DepthImage overload).
  Method method = Method::Paper;
  /// Depth images: filters applied before any method (blur, gamma).
  DepthFilter depth_filter;
  Weyrich2007Options weyrich;  ///< Method::Weyrich2007's parameters.
  Sun2009Options sun;          ///< Method::Sun2009's parameters.
  /// Method::Schuller2014's parameters. Its slab thickness (height, pixels) 0 takes scale.height
  /// (converted to pixels) when that is set, else Schuller2014Options' default.
  Schuller2014Options schuller;
  Ji2014Options ji;  ///< Method::Ji2014's parameters (a normal image's method).

  /// Adaptive needs a method that solves for heights on the mesh (Paper); Direct, Weyrich2007,
  /// Sun2009 and Ji2014 give heights on the pixel grid, which Full and Error mesh.
  MeshMode mesh = MeshMode::Adaptive;
  /// Keep only the object and a rim of background vertices (else a plaque over the whole image).
  bool cutout = false;
  /// Split of the pixel quads of the full grid (Full and Error modes, and the full-resolution
  /// reference of Adaptive).
  GridDiagonal diagonal = GridDiagonal::Rising;

  // --- Adaptive mode ---
  /// One relief per level; at least one.
  std::vector<DensityLevel> levels = {DensityLevel{}};
  FeatureOptions features;
  /// Multiplies the calibrated number of sites (kDefaultDensityScale).
  double density_scale = 1.0;
  int cvt_iterations = 3;  ///< Lloyd iterations at most.
  std::uint64_t seed = 1;  ///< Same seed, same mesh.

  // --- Budget ---
  /// Adaptive: choose the density scale so each level gets about this many facets (within 2%,
  /// at most 8 meshings). Error: stop at this many facets. 0 = off.
  std::size_t triangles = 0;
  /// Error mode: largest height error in output height units (mm with scale.width_mm, else the
  /// units of scale.height, else pixels). 0 = off.
  double max_error = 0;
  /// Error mode: largest height error as a fraction of the relief's height range. 0 = off.
  double max_error_fraction = 0;
  /// Error mode: the diagonals of the mesh (data-dependent: fewest triangles; Delaunay: the
  /// best-shaped ones).
  ErrorMeshTriangulation triangulation = ErrorMeshTriangulation::DataDependent;

  /// Heights: beta, delta, energy, slope clamp, solver.
  ReliefParams params;

  // --- Output ---
  OutputScale scale;
  /// Close the relief with walls and a flat bottom (printable).
  bool solid = false;
  /// With solid: thickness under the lowest point in output units; 0 = 5% of the width.
  double base = 0;
  /// Where the written mesh's coordinates start (after scale and solid); the default is the
  /// image's frame.
  Origin origin = Origin::Image;

  /// Adaptive: also solve at full resolution and state each level's error against it (one more
  /// solve). Full mode's error is 0 by definition; Error mode always states it (no extra cost).
  bool compare_with_full = false;
  /// Keep each adaptive level's density rho in the result (for pictures).
  bool keep_density = false;
  /// State each level's appearance error (ReliefLevel::appearance): about a tenth of a run's CPU
  /// time, so on request (the CLI asks with --report).
  bool measure_appearance = false;
  /// Keep each level's planar mesh (ReliefLevel::planar) beside its relief. False gives the planar
  /// mesh's arrays to the relief as it is made and leaves ReliefLevel::planar empty, for callers
  /// that use only the relief: then nothing is drawn or rasterised from the planar mesh
  /// (write_heightmap of the level, the triangulation picture). A full-resolution relief is then
  /// held once instead of twice: 24 bytes a pixel less at the output's peak.
  bool keep_planar_mesh = true;

  /// Called from the long stages (stage name, fraction done in [0, 1]); may be empty. Called on
  /// the thread that called make_relief.
  ProgressCallback progress;
};

/// Fills in what front ends leave to defaults, so that every front end (the command line, the
/// studio) builds the same relief from the same choices: Error mode without a triangle budget or
/// an error bound gets max_error_fraction = kDefaultMaxErrorFraction; a relief written in
/// millimetres (`millimetres`) without a width gets scale.width_mm = kDefaultWidthMm
/// (export.h).
void apply_front_end_defaults(ReliefOptions& options, bool millimetres);

/// Checks options before any work: the same rules make_relief applies, without an image.
/// \throw InvalidInputError naming the option concerned in parameter().
void validate(const ReliefOptions& options);

/// Checks options against an image before any work: what make_relief refuses from the image's
/// size and foreground alone (a triangle budget beyond its pixel grid), so that a front end can
/// refuse before it reports anything else.
/// \throw InvalidInputError as make_relief does for these (parameter "triangles").
void validate(const ReliefOptions& options, const NormalImage& image);
/// The same for a depth image.
void validate(const ReliefOptions& options, const DepthImage& depth);

/// Seconds per named stage, in the order the stages ran.
using StageTimes = std::vector<std::pair<std::string, double>>;

/// Sizes of a level's mesh and how they compare with the full pixel grid of the same image.
struct MeshStats {
  std::size_t vertices = 0, facets = 0;  ///< The relief surface (before any solid).
  std::size_t object_facets = 0;         ///< Facets with a vertex free to move.
  std::size_t full_facets = 0;           ///< The pixel grid with the same cutout.
  std::size_t full_object_facets = 0;
  double facet_ratio = 0;                            ///< facets / full_facets.
  double object_facet_ratio = 0;                     ///< object_facets / full_object_facets.
  std::size_t solid_vertices = 0, solid_facets = 0;  ///< With solid; else 0.
};

/// What error-driven meshing was asked for and what it reached (Error mode).
struct ErrorMeshSummary {
  double requested_px = 0;          ///< The bound in pixels of height (0 = none).
  std::size_t triangle_budget = 0;  ///< 0 = none.
  std::size_t insertions = 0;
  int pieces = 1;  ///< Meshed side by side, one a thread (ErrorMeshOptions::pieces).
  ErrorMeshTriangulation triangulation = ErrorMeshTriangulation::DataDependent;
  double max_error_px = 0;     ///< Reached, in pixels of height.
  double height_range_px = 0;  ///< Of the full-resolution relief.
};

/// One relief of make_relief: its planar mesh, its heights, and the mesh as it would be written.
struct ReliefLevel {
  std::string name;  ///< The level's name when there are several, else empty.
  double k = 0;      ///< Adaptive: the density exponent.
  /// The planar mesh the heights belong to (Error mode: the error-driven mesh's vertices).
  /// Full mode leaves its normals empty: they are the image's pixel normals, and at full
  /// resolution they would be a fifth of the result's memory.
  PlanarMesh planar;
  /// Heights of planar's vertices, in pixels (background 0). lift(planar, heights) is the relief
  /// in pixel units, e.g. for write_heightmap.
  Eigen::VectorXd heights;
  /// The relief as written: scaled to the output units and closed when solid.
  ReliefMesh relief;
  std::string units = "px";  ///< "mm" with scale.width_mm, else "px".
  double xy_scale = 1;       ///< Output units per pixel in x and y.
  double z_scale = 1;        ///< Output height units per pixel of height.
  /// Of the relief surface in output units (before any solid), above the background: in the
  /// image's frame, before the origin's offset.
  double z_min = 0, z_max = 0;
  /// Added to every vertex of relief for options.origin (zero for the image's frame), output
  /// units: relief = scaled (and closed) relief + offset.
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  MeshStats stats;

  // Mode-specific figures.
  AdaptiveMeshReport adaptive;  ///< Adaptive: the last meshing.
  double density_scale = 0;     ///< Adaptive: the absolute density scale used.
  int resample_rounds = 0;      ///< Adaptive: meshings done (more than 1 with a triangle budget).
  ErrorMeshSummary error_mesh;  ///< Error mode.
  std::vector<float> density;   ///< Adaptive with keep_density: rho, width * height values.

  SolveReport solve;
  /// Against the full-resolution relief (Full: zero; Error: always; Adaptive: with
  /// compare_with_full).
  std::optional<HeightError> error_vs_full;
  StageTimes seconds;  ///< This level's stages.
  /// What the user should know about this level (one line each), e.g. a triangle budget that
  /// could not be met. The library never prints: front ends show these.
  std::vector<std::string> warnings;
  /// With measure_appearance: how well the relief reproduces the image's normals,
  /// appearance_error of the relief in its pixel frame (before output scale and solid), without
  /// the per-pixel field.
  std::optional<AppearanceError> appearance;
};

/// The outcome of make_relief.
struct ReliefResult {
  int width = 0, height = 0;  ///< Of the image.
  Method method = Method::Paper;
  MeshMode mesh = MeshMode::Adaptive;
  FeatureMap features;  ///< Adaptive: the feature lines used by every level.
  StageTimes seconds;   ///< Stages shared by all levels (features, distance, full reference).
  std::vector<ReliefLevel> levels;  ///< One per density level (Adaptive), else one.
};

/// Writes a level's CAM heightmap (write_heightmap, export.h) of its width x height image: its
/// heights in pixel units, the grey levels labelled in its output units and origin. Returns the
/// white level in pixels. \throw as write_heightmap.
double write_heightmap(std::ostream& out, const ReliefLevel& level, int width, int height);

/// Builds the relief(s) of a normal image: mesh, solve, error-driven remeshing, output scale and
/// solid, with the figures of every stage. Deterministic for given options. Method::Ji2014 makes
/// its heights on the pixel grid (ji2014, methods.h) and meshes them as Full or Error mode does.
/// \throw InvalidInputError for bad options (parameter() names the option; a method other than
///        Paper or Ji2014 needs a depth image: parameter "method") or an image without foreground;
///        SolverError if a valid problem does not solve.
ReliefResult make_relief(const NormalImage& image, const ReliefOptions& options = {});

/// As above, for an image the caller no longer needs: its normals are freed as soon as no stage
/// needs them (before the solve), which lowers the peak memory of an adaptive relief by 12 bytes
/// a pixel. The same relief, bit for bit. On return `image` keeps its size and foreground; its
/// normals may be empty.
ReliefResult make_relief(NormalImage&& image, const ReliefOptions& options = {});

/// Builds the relief of a depth image: the depth filters, then options.method's heights on the
/// pixel grid (Direct, Weyrich2007, Sun2009), meshed as make_relief meshes the paper's
/// full-resolution relief (Full or Error mode), with the same output scale, solid and figures.
/// The level's appearance error is measured against the filtered depth's normals; in Error mode
/// error_vs_full is stated with compare_with_full or measure_appearance (error_mesh always holds
/// the largest error). Method::Paper (and Method::Ji2014)
/// runs the paper's pipeline on the filtered depth's normals (normals_from_depth), in any mesh
/// mode, and says so in the level's warnings.
/// \throw InvalidInputError for bad options (Adaptive with a method other than Paper: parameter
///        "mesh"), a depth image without foreground or whose arrays do not match its size;
///        SolverError if Weyrich2007's integration does not solve.
ReliefResult make_relief(const DepthImage& depth, const ReliefOptions& options = {});

/// The peak heap memory make_relief is expected to need for a width x height image of which
/// `object_pixels` are object (foreground; when not known, every pixel: the worst case), in
/// bytes, for a front end to compare with the memory it has before it starts. A model of what
/// each stage holds, calibrated on the armadillo rendered at 1024 and 4096 px (within about 15%
/// there); the library does not look at the machine. Linear in the pixels.
/// \throw InvalidInputError for a size below 1 x 1 or object_pixels above width * height.
std::size_t estimate_peak_bytes(int width, int height, const ReliefOptions& options,
                                std::optional<std::size_t> object_pixels = std::nullopt);

/// Builds the relief of a 3D model seen from `view`. Method::Schuller2014 deforms the model
/// (schuller2014), renders the deformed model's depth from the view (render_model, orthographic)
/// and meshes it as make_relief(DepthImage) meshes Direct's heights (Full or Error mode), with
/// the same output scale, solid and figures; the level's appearance error is measured against
/// the input model's rendered normals. Its stages: "render" (the input), "schuller2014" (the
/// deformation), "render deformed". Other methods render the model (normals for Paper, depth for
/// the depth methods) and run the image overloads.
/// \throw InvalidInputError as those overloads, render_model and schuller2014 (a model not in
///        view: parameter "view"); SolverError.
ReliefResult make_relief(const ReliefMesh& model, const RenderOptions& view,
                         const ReliefOptions& options = {});

/// A relief kept live for editing: the image, the options, the planar mesh and the factorised
/// blending system of the first level. Edits that keep the mesh and the matrix (new normals,
/// another delta) cost a right-hand side and a solve; others rebuild only what they must.
///
/// The planar mesh is kept across normal edits, so an adaptive mesh still follows the features
/// of the image it was built from until remesh(); Full and Error modes are exact after every
/// update (Error mode remeshes the new heights each time).
///
/// Thread safety: a session is not safe to use from two threads at once (every update mutates
/// it); distinct sessions share nothing and may be used from different threads.
class ReliefSession {
 public:
  /// Builds the first relief (as make_relief with the first level only).
  /// \throw as make_relief; InvalidInputError (parameter "method") for a method other than Paper.
  ReliefSession(NormalImage image, ReliefOptions options);
  ~ReliefSession();
  ReliefSession(ReliefSession&&) noexcept;
  ReliefSession& operator=(ReliefSession&&) noexcept;

  [[nodiscard]] const NormalImage& image() const;
  [[nodiscard]] const ReliefOptions& options() const;
  /// The current relief.
  [[nodiscard]] const ReliefLevel& level() const;

  /// What the last update had to redo.
  struct Update {
    bool remeshed = false;    ///< The planar mesh was rebuilt.
    bool refactored = false;  ///< The blending system was assembled and factorised again.
    double seconds = 0;
  };
  [[nodiscard]] const Update& last_update() const;

  /// New normals for every pixel (width * height unit vectors; background pixels ignored). The
  /// foreground is unchanged. Re-solves on the kept factorisation.
  /// \throw InvalidInputError for the wrong number of normals or non-finite values.
  const ReliefLevel& set_normals(std::vector<Eigen::Vector3f> normals);
  /// A new image of the same size: when only normals differ, as set_normals; when the
  /// foreground differs, remeshes and refactors.
  const ReliefLevel& set_image(NormalImage image);
  /// New options; re-solves, refactors or remeshes only as far as the change needs (delta and
  /// the output scale: a solve or less; beta, energy, solver: a refactorisation; mesh options: a
  /// remesh).
  const ReliefLevel& set_options(ReliefOptions options);
  /// Rebuilds the planar mesh from the current image (new features) and refactors.
  const ReliefLevel& remesh();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace basrelief
