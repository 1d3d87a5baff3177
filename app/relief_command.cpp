// `basrelief relief`: options in, make_relief, files out.

#include <filesystem>
#include <sstream>

#include "basrelief/export.h"
#include "basrelief/io.h"
#include "basrelief/pipeline.h"
#include "basrelief/render.h"
#include "basrelief/report.h"
#include "cli.h"
#include "output_files.h"

namespace basrelief::cli {

namespace br = basrelief;
namespace fs = std::filesystem;

namespace {

struct ReliefCommand {
  std::string input, output, mask, heightmap, preview, report;
  std::string save_features, save_density, save_triangulation;
  std::string normal_y = "auto", energy = "gradient", solver = "auto", diagonal = "rising",
              facet_target = "pixels";
  std::string mesh = "adaptive", k = "5/9";
  bool full = false, cutout = false, solid = false, quiet = false, compare_full = false,
       no_compare_full = false;
  double beta = 0.1, delta = 15.0, max_slope = 5.0;
  double density_scale = 1.0, canny_low = -1,
         canny_high = -1;  // density_scale multiplies the default
  int cvt_iterations = 3;
  std::uint64_t seed = 1;
  std::optional<long> triangles;
  std::string max_error;  // "E" in output height units or "E%" of the relief's height
  std::optional<double> height, width_mm, base;
  std::string units;  // "mm", "px", or empty: mm for .stl and .3mf, px otherwise
  std::size_t max_pixels = std::size_t{1} << 24;
  ViewOptions view;  // when INPUT is a 3D model
  bool preview_oblique = false;
};

std::vector<std::string> split_list(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  std::string part;
  while (std::getline(ss, part, ',')) out.push_back(part);
  return out;
}

// "out.stl" -> "out-k5_9.stl" when several levels are written.
std::string with_suffix(const std::string& path, const std::string& suffix) {
  if (path.empty() || suffix.empty()) return path;
  const fs::path p(path);
  return (p.parent_path() / (p.stem().string() + suffix + p.extension().string())).string();
}

// What only the command line can get wrong: paths, extensions, flags that contradict.
// Slicers read STL and 3MF coordinates as millimetres: a 1024 px image taken 1:1 is a 1 m plaque
// no printer takes. 100 mm fits every common bed and is a usual plaque size.
constexpr double kDefaultWidthMm = 100;

std::string output_units(const ReliefCommand& cmd) {
  if (!cmd.units.empty()) return cmd.units;
  if (cmd.width_mm) return "mm";
  const std::string ext = lower_ext(cmd.output);
  return ext == ".stl" || ext == ".3mf" ? "mm" : "px";
}

void validate_command(const ReliefCommand& cmd) {
  if (!br::is_mesh_extension(cmd.output))
    throw br::InvalidInputError("output '" + cmd.output +
                                "' has no known mesh extension (use .stl, .3mf, .ply or .obj)");
  require_writable(cmd.output, "mesh");
  for (const auto& [path, what] : {std::pair{&cmd.heightmap, "--heightmap"},
                                   {&cmd.preview, "--preview"},
                                   {&cmd.save_features, "--save-features"},
                                   {&cmd.save_density, "--save-density"},
                                   {&cmd.save_triangulation, "--save-triangulation"}}) {
    if (path->empty()) continue;
    if (lower_ext(*path) != ".png")
      throw br::InvalidInputError(std::string(what) + " '" + *path + "' must end in .png");
    require_writable(*path, what);
  }
  if (!cmd.report.empty()) require_writable(cmd.report, "report");
  if (cmd.max_pixels == 0) throw br::InvalidInputError("--max-pixels must be > 0");
  const bool full = cmd.full || cmd.mesh == "full";
  if (cmd.full && cmd.mesh != "adaptive" && cmd.mesh != "full")
    throw br::InvalidInputError("--full contradicts --mesh " + cmd.mesh);
  if (full && (cmd.triangles || !cmd.save_features.empty() || !cmd.save_density.empty()))
    throw br::InvalidInputError(
        "--triangles, --save-features and --save-density need --mesh adaptive");
  if (cmd.triangles && *cmd.triangles < 2)
    throw br::InvalidInputError("--triangles must be at least 2");
  if (cmd.mesh == "error" && (!cmd.save_features.empty() || !cmd.save_density.empty()))
    throw br::InvalidInputError("--save-features and --save-density need --mesh adaptive");
  if (cmd.mesh != "error" && !cmd.max_error.empty())
    throw br::InvalidInputError("--max-error needs --mesh error");
  if (cmd.base && !(*cmd.base > 0)) throw br::InvalidInputError("--base must be > 0");
  if (cmd.height && !(*cmd.height > 0)) throw br::InvalidInputError("--height must be > 0");
  if (cmd.width_mm && !(*cmd.width_mm > 0)) throw br::InvalidInputError("--width-mm must be > 0");
  if (cmd.width_mm && cmd.units == "px")
    throw br::InvalidInputError("--width-mm contradicts --units px");
}

// The command's options as the library's.
br::ReliefOptions relief_options(const ReliefCommand& cmd) {
  br::ReliefOptions o;
  o.mesh = (cmd.full || cmd.mesh == "full") ? br::MeshMode::Full
           : cmd.mesh == "error"            ? br::MeshMode::Error
                                            : br::MeshMode::Adaptive;
  o.cutout = cmd.cutout;
  o.diagonal = cmd.diagonal == "falling" ? br::GridDiagonal::Falling : br::GridDiagonal::Rising;
  o.levels.clear();
  for (const std::string& k : split_list(cmd.k)) o.levels.push_back(br::parse_density_level(k));
  o.features.canny_low = cmd.canny_low;
  o.features.canny_high = cmd.canny_high;
  o.density_scale = cmd.density_scale;
  o.cvt_iterations = cmd.cvt_iterations;
  o.seed = cmd.seed;
  if (cmd.triangles) o.triangles = static_cast<std::size_t>(std::max(0L, *cmd.triangles));
  if (!cmd.max_error.empty()) {
    std::string e = cmd.max_error;
    const bool percent = e.back() == '%';
    if (percent) e.pop_back();
    double value = 0;
    try {
      value = br::parse_fraction(e);
    } catch (const br::InvalidInputError&) {
      throw br::InvalidInputError("--max-error takes a number or a percentage, not '" +
                                  cmd.max_error + "'");
    }
    if (!(value > 0)) throw br::InvalidInputError("--max-error must be > 0");
    (percent ? o.max_error_fraction : o.max_error) = percent ? value / 100.0 : value;
  }
  o.params.beta = cmd.beta;
  o.params.delta = cmd.delta;
  o.params.max_slope = cmd.max_slope;
  o.params.energy = cmd.energy == "gradient" ? br::Energy::Gradient : br::Energy::Paper;
  o.params.facet_target =
      cmd.facet_target == "pixels" ? br::FacetTarget::Pixels : br::FacetTarget::Vertices;
  const std::map<std::string, br::SolverKind> solvers = {{"auto", br::SolverKind::Auto},
                                                         {"mg", br::SolverKind::Multigrid},
                                                         {"dct", br::SolverKind::Dct},
                                                         {"direct", br::SolverKind::Direct}};
  o.params.solver = solvers.at(cmd.solver);
  o.scale.height = cmd.height.value_or(0.0);
  o.scale.width_mm = cmd.width_mm.value_or(0.0);
  if (!cmd.width_mm && output_units(cmd) == "mm") o.scale.width_mm = kDefaultWidthMm;
  o.solid = cmd.solid;
  o.base = cmd.base.value_or(0.0);
  if (o.base > 0 && !o.solid) throw br::InvalidInputError("--base only makes sense with --solid");
  // With --report the adaptive relief's cost is stated against full resolution (one more
  // solve) unless --no-compare-full.
  o.compare_with_full = o.mesh == br::MeshMode::Adaptive &&
                        (cmd.compare_full || (!cmd.report.empty() && !cmd.no_compare_full));
  o.keep_density = !cmd.save_density.empty();
  o.measure_appearance = !cmd.report.empty();
  return o;
}

// The normal image of the input: read, or rendered when the input is a 3D model.
br::NormalImage input_image(const ReliefCommand& cmd, Progress& progress, br::LoadReport& loaded,
                            double& seconds) {
  br::NormalImage image;
  if (br::is_model_path(cmd.input)) {
    progress.begin("render");
    image = br::render_model(br::read_mesh(cmd.input), render_options(cmd.view)).image;
    seconds = progress.end();
    loaded.background_from = "render";
    loaded.normal_y_decision = "up (rendered from the model)";
    loaded.foreground_pixels =
        static_cast<std::size_t>(std::count(image.foreground.begin(), image.foreground.end(), 1));
    if (loaded.foreground_pixels == 0) throw br::InvalidInputError("the model is not in view");
  } else {
    br::LoadOptions load;
    load.normal_y = cmd.normal_y == "up"     ? br::NormalY::Up
                    : cmd.normal_y == "down" ? br::NormalY::Down
                                             : br::NormalY::Auto;
    load.mask_path = cmd.mask;
    load.max_pixels = cmd.max_pixels;
    progress.begin("load");
    image = br::load_normal_image(cmd.input, load, &loaded);
    seconds = progress.end();
    progress.note("normal y: " + loaded.normal_y_decision);
  }
  if (loaded.repaired_pixels > 0)
    progress.note("repaired " + std::to_string(loaded.repaired_pixels) + " invalid normals");
  return image;
}

std::string number(double v, int digits = 3) {
  char text[32];
  std::snprintf(text, sizeof text, "%.*g", digits, v);
  return text;
}

// The line that says what a mesh file holds: its triangles, its size, its height and how far it
// is from the full-resolution relief where that is known.
std::string mesh_summary(const std::string& path, const br::ReliefLevel& level) {
  const br::ReliefMesh& m = level.relief;
  const Eigen::Vector3d lo = m.vertices.colwise().minCoeff(), hi = m.vertices.colwise().maxCoeff();
  std::string line = "wrote " + path + ": " + std::to_string(m.triangles.rows()) + " triangles, " +
                     number(hi.x() - lo.x(), 4) + " x " + number(hi.y() - lo.y(), 4) + " x " +
                     number(hi.z() - lo.z(), 4) + " " + level.units + ", relief height " +
                     number(level.z_max - level.z_min, 4) + " " + level.units;
  if (level.error_mesh.height_range_px > 0)
    line +=
        ", max error " + number(level.error_mesh.max_error_px * level.z_scale) + " " + level.units;
  else if (level.error_vs_full && level.error_vs_full->reference_range > 0 &&
           level.error_vs_full->max > 0)
    line += ", max error vs full resolution " + number(100 * level.error_vs_full->max) +
            "% of the height (RMS " + number(100 * level.error_vs_full->rms) + "%)";
  return line;
}

// Every output of the run, with the suffix of each level, declared before any work.
void declare_outputs(const ReliefCommand& cmd, const br::ReliefOptions& options,
                     OutputFiles& files) {
  std::vector<std::string> suffixes = {""};
  if (options.mesh == br::MeshMode::Adaptive && options.levels.size() > 1) {
    suffixes.clear();
    for (const br::DensityLevel& level : options.levels) suffixes.push_back("-k" + level.name);
  }
  if (!cmd.save_features.empty()) files.declare(cmd.save_features, "feature picture");
  for (const std::string& suffix : suffixes)
    for (const auto& [path, what] : {std::pair{&cmd.output, "mesh"},
                                     {&cmd.heightmap, "heightmap"},
                                     {&cmd.preview, "preview"},
                                     {&cmd.report, "report"},
                                     {&cmd.save_density, "density picture"},
                                     {&cmd.save_triangulation, "triangulation picture"}})
      if (!path->empty()) files.declare(with_suffix(*path, suffix), what);
}

int run_relief(const ReliefCommand& cmd) {
  validate_command(cmd);
  br::ReliefOptions options = relief_options(cmd);
  br::validate(options);
  OutputFiles files({cmd.input, cmd.mask});
  declare_outputs(cmd, options, files);
  files.remove_stale();
  Progress progress(cmd.quiet);
  options.progress = progress.callback();
  const auto start = Clock::now();

  br::LoadReport loaded;
  double load_seconds = 0;
  const br::NormalImage image = input_image(cmd, progress, loaded, load_seconds);
  if (!cmd.width_mm && output_units(cmd) == "mm")
    progress.note("units: mm, " + number(kDefaultWidthMm) + " mm wide (" +
                  (cmd.units.empty() ? "the default for " + lower_ext(cmd.output) : "--units mm") +
                  "; --width-mm sets the width, --units px keeps pixels)");
  const br::ReliefResult result = br::make_relief(image, options);

  if (!cmd.save_features.empty())
    files.write(cmd.save_features, [&](std::ostream& out) {
      br::write_mask_picture(out, image.width, image.height, result.features.feature);
    });
  std::vector<std::string> summary;
  for (std::size_t i = 0; i < result.levels.size(); ++i) {
    const br::ReliefLevel& level = result.levels[i];
    for (const std::string& warning : level.warnings)
      progress.note("warning: " + (level.name.empty() ? "" : "k = " + level.name + ": ") + warning);
    const std::string suffix = level.name.empty() ? "" : "-k" + level.name;
    progress.begin("write");
    const auto write_start = Clock::now();
    br::ReportContext context;
    context.input_path = cmd.input;
    context.load = loaded;
    context.output_path = with_suffix(cmd.output, suffix);
    context.seconds_before = {{"load", load_seconds}};
    if (!cmd.save_density.empty())
      files.write(with_suffix(cmd.save_density, suffix), [&](std::ostream& out) {
        br::write_field_picture(out, image.width, image.height, level.density);
      });
    if (!cmd.heightmap.empty())
      context.bytes_written.emplace_back(
          "heightmap", files.write(with_suffix(cmd.heightmap, suffix), [&](std::ostream& out) {
            br::write_heightmap(out, br::lift(level.planar, level.heights), image.width,
                                image.height);
          }));
    if (!cmd.save_triangulation.empty())
      files.write(with_suffix(cmd.save_triangulation, suffix), [&](std::ostream& out) {
        br::write_triangulation_picture(out, image, level.planar);
      });
    const br::MeshFormat format = br::mesh_format_of(cmd.output);
    context.bytes_written.emplace_back(
        "mesh", files.write(context.output_path,
                            [&](std::ostream& out) { br::write_mesh(out, level.relief, format); }));
    summary.push_back(mesh_summary(context.output_path, level));
    for (const std::string* path : {&cmd.heightmap, &cmd.preview, &cmd.report})
      if (!path->empty()) summary.push_back("wrote " + with_suffix(*path, suffix));
    if (!cmd.preview.empty())
      context.bytes_written.emplace_back(
          "preview", files.write(with_suffix(cmd.preview, suffix), [&](std::ostream& out) {
            br::write_mesh_preview(
                out, level.relief,
                preview_view(cmd.preview_oblique, std::max(image.width, image.height)));
          }));
    progress.end();
    context.seconds_after = {{"write", seconds_since(write_start)},
                             {"total", seconds_since(start)}};
    if (!cmd.report.empty())
      files.write(with_suffix(cmd.report, suffix), [&](std::ostream& out) {
        out << br::relief_report_json(result, i, options, context);
      });
  }
  files.commit();
  for (const std::string& line : summary) progress.note(line);
  return 0;
}

}  // namespace

Command add_relief_command(CLI::App& app) {
  auto cmd_ptr = std::make_shared<ReliefCommand>();
  ReliefCommand& cmd = *cmd_ptr;
  CLI::App* relief = app.add_subcommand("relief", "Build a relief mesh from a normal image");
  relief->add_option("INPUT", cmd.input, "Normal image: PNG (8/16-bit), TIFF or OpenEXR")
      ->required();
  relief
      ->add_option("-o,--output", cmd.output,
                   "Output mesh: .stl (binary), .3mf, .ply (binary) or .obj")
      ->required();
  relief
      ->add_option("--normal-y", cmd.normal_y,
                   "Green channel: up (OpenGL), down (DirectX), auto (decided from the data)")
      ->check(CLI::IsMember({"up", "down", "auto"}))
      ->capture_default_str();
  relief->add_option("--mask", cmd.mask, "Mask image: nonzero = object (overrides alpha)");
  relief
      ->add_option("--mesh", cmd.mesh,
                   "adaptive (the paper's feature-aware resampling), full (pixel grid) or error "
                   "(full solve, then the smallest mesh for --max-error or --triangles)")
      ->check(CLI::IsMember({"adaptive", "full", "error"}))
      ->capture_default_str();
  relief->add_flag("--full", cmd.full, "Same as --mesh full");
  relief
      ->add_option(
          "--k", cmd.k,
          "Density exponent(s): rho = 1/d^k; a list such as 1/2,5/9,5/7 writes one relief each")
      ->capture_default_str();
  relief->add_option("--density-scale", cmd.density_scale, "Multiplies the number of sites")
      ->capture_default_str();
  relief->add_option("--triangles", cmd.triangles,
                     "Adaptive: choose the density scale to get about N triangles (within 5%); "
                     "error: stop at N");
  relief->add_option("--max-error", cmd.max_error,
                     "With --mesh error: largest height error, in output height units, or E% of "
                     "the relief's height");
  relief->add_option("--cvt-iterations", cmd.cvt_iterations, "Lloyd iterations at most")
      ->capture_default_str();
  relief->add_option("--seed", cmd.seed, "Seed of the site sampling (same seed, same mesh)")
      ->capture_default_str();
  relief->add_option("--canny-low", cmd.canny_low, "Canny low threshold (default: automatic)");
  relief->add_option("--canny-high", cmd.canny_high, "Canny high threshold (default: automatic)");
  relief->add_option("--save-features", cmd.save_features, "Write the feature lines as a PNG");
  relief->add_option("--save-density", cmd.save_density, "Write the density rho as a PNG");
  relief->add_option("--save-triangulation", cmd.save_triangulation,
                     "Write the planar mesh over the image as a PNG");
  relief->add_flag(
      "--compare-full", cmd.compare_full,
      "Also solve at full resolution and report the adaptive relief's error against it");
  relief->add_flag("--no-compare-full", cmd.no_compare_full,
                   "With --report: skip the full-resolution comparison (saves one full solve)");
  relief->add_flag("--cutout", cmd.cutout,
                   "Keep only the object and a one-pixel rim, not the plaque");
  relief
      ->add_option("--diagonal", cmd.diagonal,
                   "Pixel-quad split of the grid: rising (/) or falling (\\)")
      ->check(CLI::IsMember({"rising", "falling"}))
      ->capture_default_str();
  relief
      ->add_option("--energy", cmd.energy, "Facet energy: paper (Eq. 5) or gradient (isotropic P1)")
      ->check(CLI::IsMember({"paper", "gradient"}))
      ->capture_default_str();
  relief
      ->add_option("--facet-target", cmd.facet_target,
                   "Adaptive facets' target slope: pixels (mean of the full-resolution facets "
                   "under it) or vertices (the paper's average of three vertex normals)")
      ->check(CLI::IsMember({"pixels", "vertices"}))
      ->capture_default_str();
  relief
      ->add_option("--beta", cmd.beta, "Style: pull toward delta (0 = pure integration), per px^2")
      ->capture_default_str();
  relief->add_option("--delta", cmd.delta, "Height the relief is pulled toward, in pixels")
      ->capture_default_str();
  relief->add_option("--max-slope", cmd.max_slope, "Largest target slope (silhouettes are clamped)")
      ->capture_default_str();
  relief
      ->add_option("--solver", cmd.solver,
                   "auto, mg (multigrid CG), dct (DCT-preconditioned CG) or direct (LDL^T)")
      ->check(CLI::IsMember({"auto", "mg", "dct", "direct"}))
      ->capture_default_str();
  relief->add_option("--height", cmd.height,
                     "Rescale so the highest point is H (mm with --width-mm)");
  relief->add_option("--width-mm", cmd.width_mm, "Scale the whole relief to this width in mm");
  relief
      ->add_option("--units", cmd.units,
                   "mm or px; default mm for .stl and .3mf (100 mm wide unless --width-mm), px for "
                   ".ply and .obj")
      ->check(CLI::IsMember({"mm", "px"}));
  relief->add_flag("--solid", cmd.solid,
                   "Close the relief with walls and a flat bottom (printable)");
  relief->add_option("--base", cmd.base,
                     "With --solid: thickness under the lowest point (default 5% of width)");
  relief->add_option("--heightmap", cmd.heightmap,
                     "Also write a 16-bit greyscale PNG heightmap (CAM)");
  relief->add_option("--preview", cmd.preview,
                     "Also write a shaded PNG picture of the relief (as written: units, solid)");
  relief->add_flag("--oblique", cmd.preview_oblique,
                   "Preview from an oblique view that shows the height");
  relief->add_option("--report", cmd.report, "Write figures and stage times as JSON");
  relief->add_option("--max-pixels", cmd.max_pixels, "Refuse larger images")->capture_default_str();
  add_view_options(relief, cmd.view);
  relief->add_flag("-q,--quiet", cmd.quiet, "No progress or notes on stderr");
  return {relief, [cmd_ptr] { return run_relief(*cmd_ptr); }};
}

}  // namespace basrelief::cli
