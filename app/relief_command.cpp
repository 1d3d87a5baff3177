// `basrelief relief`: options in, make_relief, files out.

#include "relief_command.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "basrelief/export.h"
#include "basrelief/io.h"
#include "basrelief/pipeline.h"
#include "basrelief/render.h"
#include "basrelief/report.h"
#include "cli.h"
#include "heap.h"
#include "output_files.h"

namespace basrelief::cli {

namespace br = basrelief;
namespace fs = std::filesystem;

// Declared in relief_command.h (batch_command.cpp runs it once per input).
struct ReliefCommand {
  std::string input, output, mask, heightmap, preview, report;
  std::string background = "auto";
  std::string origin = "image";
  std::string format;  // stl, ply, obj, 3mf; "" = from the output's extension (stl for "-")
  std::string save_features, save_density, save_triangulation;
  std::string normal_y = "auto", energy = "gradient", solver = "auto", diagonal = "rising",
              facet_target = "pixels", triangulation;  // triangulation "": data
  std::string mesh, k = "5/9";                         // mesh "": see mesh_of
  std::string input_kind = "auto", method = "paper";
  bool invert = false;
  double depth_scale = 0;
  br::DepthFilter filter;
  br::Weyrich2007Options weyrich;
  br::Sun2009Options sun;
  br::Schuller2014Options schuller;
  bool schuller_no_order = false;
  std::string sun_windows = "0.125,0.25,0.5";
  br::Ji2014Options ji;
  std::string ji_outline = "zero", layers;
  bool adaptive_options_given = false;  // an option only the adaptive mesh uses (set after parsing)
  bool threads_given = false;           // --threads (set after parsing)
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
  // 2^27: an 8192 x 8192 panel and hmm's 9490 x 9490 pass; what does not fit in memory is
  // refused by the estimate below (max_memory), not by this count.
  std::size_t max_pixels = std::size_t{1} << 27;
  std::string max_memory;  // "8G", "500M", bytes; empty: the memory the machine has available
  ViewOptions view;        // when INPUT is a 3D model
  bool preview_oblique = false;
};

namespace {

// "8G", "500M", "64K" or a number of bytes.
std::size_t parse_bytes(const std::string& text) {
  std::size_t used = 0;
  double value = -1;
  try {
    value = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  double unit = 1;
  const std::string suffix = text.substr(used);
  if (suffix == "K" || suffix == "k")
    unit = 1024.0;
  else if (suffix == "M" || suffix == "m")
    unit = 1024.0 * 1024;
  else if (suffix == "G" || suffix == "g")
    unit = 1024.0 * 1024 * 1024;
  else if (!suffix.empty())
    used = 0;
  if (used == 0 || !(value > 0) || !std::isfinite(value * unit) || value * unit > 1e18)
    throw br::InvalidInputError(
        "--max-memory takes a size such as 8G, 500M or a number of bytes, "
        "not '" +
        text + "'");
  return static_cast<std::size_t>(value * unit);
}

// MemAvailable of /proc/meminfo (what can be allocated without swapping), 0 when unknown.
std::size_t available_memory() {
  std::ifstream in("/proc/meminfo");
  std::string key;
  std::size_t kib = 0;
  std::string unit;
  while (in >> key >> kib >> unit)
    if (key == "MemAvailable:") return kib * 1024;
  return 0;
}

std::string gigabytes(std::size_t bytes) {
  char text[32];
  std::snprintf(text, sizeof text, "%.2f GB", static_cast<double>(bytes) / 1e9);
  return text;
}

// Refuses, before the relief is built, an image whose relief would not fit: the library's
// estimate against --max-memory or the memory available now. Returns the estimate.
std::size_t require_memory(const ReliefCommand& cmd, const br::ReliefOptions& options, int width,
                           int height, const std::vector<std::uint8_t>& foreground) {
  const auto object =
      static_cast<std::size_t>(std::count(foreground.begin(), foreground.end(), std::uint8_t{1}));
  const std::size_t need = br::estimate_peak_bytes(width, height, options, object);
  const std::size_t have =
      cmd.max_memory.empty() ? available_memory() : parse_bytes(cmd.max_memory);
  if (have == 0) return need;  // unknown: nothing to compare with
  if (need > have)
    throw br::InvalidInputError(
        "the relief of this " + std::to_string(width) + " x " + std::to_string(height) +
            " image needs about " + gigabytes(need) + " of memory, more than the " +
            gigabytes(have) + (cmd.max_memory.empty() ? " available" : " allowed"),
        "max_memory");
  return need;
}

// How much of the heap a full-resolution relief of a normal image (the paper's method) surely
// touches beyond the image it holds already, for fault_in_heap (heap.h): 0.6 of the per-pixel
// part of `need` (estimate_peak_bytes; within about 15% where it was calibrated, and the image
// holds 13 bytes a pixel of it). At 4096 px that is 814 MB of the run's 1.21 GB peak, which it
// leaves as it was (2048 px: 0.30 GB, 8192 px: 4.7 GB; see fault_in_heap on the threads). In
// rounds like bench_scale's (FFT, adaptive, full, error; 2026-12-14), the 4096 px full run's
// median went 4.42 -> 3.75 s (6 rounds) and 3.98 -> 3.83 s (5); the error mode, whose solve is the
// same, showed no gain (8.72 -> 8.86 s, 8.50 -> 9.36 s), so it is not done there.
std::size_t full_resolution_first_touches(const br::ReliefOptions& options, std::size_t need) {
  const std::size_t fixed = br::estimate_peak_bytes(1, 1, options, 0);
  return need > fixed ? static_cast<std::size_t>(0.6 * static_cast<double>(need - fixed)) : 0;
}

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

// The mesh mode asked for, or the default: the paper's adaptive mesh when an option only it uses
// is given, else the error-driven mesh within the library's default bound
// (kDefaultMaxErrorFraction, pipeline.h).
std::string mesh_of(const ReliefCommand& cmd) {
  if (cmd.full) return "full";
  if (!cmd.mesh.empty()) return cmd.mesh;
  return cmd.adaptive_options_given ? "adaptive" : "error";
}

// What only the command line can get wrong: paths, extensions, flags that contradict.

// The mesh's format: --format for standard output (binary STL unless said), else the extension,
// which --format may repeat but not contradict.
br::MeshFormat mesh_format(const ReliefCommand& cmd) {
  const std::map<std::string, br::MeshFormat> formats = {{"stl", br::MeshFormat::Stl},
                                                         {"ply", br::MeshFormat::Ply},
                                                         {"obj", br::MeshFormat::Obj},
                                                         {"3mf", br::MeshFormat::ThreeMf}};
  if (is_stdout(cmd.output))
    return cmd.format.empty() ? br::MeshFormat::Stl : formats.at(cmd.format);
  if (!br::is_mesh_extension(cmd.output))
    throw br::InvalidInputError("output '" + cmd.output +
                                "' has no known mesh extension (use .stl, .3mf, .ply or .obj)");
  const br::MeshFormat format = br::mesh_format_of(cmd.output);
  if (!cmd.format.empty() && formats.at(cmd.format) != format)
    throw br::InvalidInputError("--format " + cmd.format + " contradicts the output '" +
                                cmd.output + "'");
  return format;
}

std::string output_units(const ReliefCommand& cmd) {
  if (!cmd.units.empty()) return cmd.units;
  if (cmd.width_mm) return "mm";
  return br::is_millimetre_format(mesh_format(cmd)) ? "mm" : "px";
}

std::string format_name(br::MeshFormat format) {
  switch (format) {
    case br::MeshFormat::Stl:
      return ".stl";
    case br::MeshFormat::Ply:
      return ".ply";
    case br::MeshFormat::Obj:
      return ".obj";
    case br::MeshFormat::ThreeMf:
      break;
  }
  return ".3mf";
}

// How summary lines name an output.
std::string shown(const std::string& path) { return is_stdout(path) ? "stdout" : path; }

void validate_command(const ReliefCommand& cmd) {
  mesh_format(cmd);
  if (!is_stdout(cmd.output)) require_writable(cmd.output, "mesh");
  if (is_stdout(cmd.output) && is_stdout(cmd.report))
    throw br::InvalidInputError("-o - and --report - both go to standard output: only one can");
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
  if (!cmd.report.empty() && !is_stdout(cmd.report)) require_writable(cmd.report, "report");
  if (cmd.max_pixels == 0) throw br::InvalidInputError("--max-pixels must be > 0");
  if (!cmd.max_memory.empty()) parse_bytes(cmd.max_memory);  // refused before any work
  if (!cmd.layers.empty() && cmd.method != "ji2014")
    throw br::InvalidInputError("--layers is for --method ji2014");
  br::parse_background(cmd.background);  // refused before any work
  const std::string mesh = mesh_of(cmd);
  const bool full = mesh == "full";
  if (cmd.full && !cmd.mesh.empty() && cmd.mesh != "full")
    throw br::InvalidInputError("--full contradicts --mesh " + cmd.mesh);
  if (full && (cmd.triangles || !cmd.save_features.empty() || !cmd.save_density.empty()))
    throw br::InvalidInputError(
        "--triangles, --save-features and --save-density need --mesh adaptive");
  if (cmd.triangles && *cmd.triangles < 2)
    throw br::InvalidInputError("--triangles must be at least 2");
  if (mesh == "error" && (!cmd.save_features.empty() || !cmd.save_density.empty()))
    throw br::InvalidInputError("--save-features and --save-density need --mesh adaptive");
  if (mesh != "error" && !cmd.max_error.empty())
    throw br::InvalidInputError("--max-error needs --mesh error");
  if (mesh != "error" && !cmd.triangulation.empty())
    throw br::InvalidInputError("--triangulation needs --mesh error");
  if (cmd.base && !(*cmd.base > 0)) throw br::InvalidInputError("--base must be > 0");
  if (cmd.height && !(*cmd.height > 0)) throw br::InvalidInputError("--height must be > 0");
  if (cmd.width_mm && !(*cmd.width_mm > 0)) throw br::InvalidInputError("--width-mm must be > 0");
  if (cmd.width_mm && cmd.units == "px")
    throw br::InvalidInputError("--width-mm contradicts --units px");
}

// The command's options as the library's.
br::ReliefOptions relief_options(const ReliefCommand& cmd) {
  br::ReliefOptions o;
  const std::string mesh = mesh_of(cmd);
  o.mesh = br::parse_mesh_mode(mesh);
  const std::map<std::string, br::Method> methods = {{"paper", br::Method::Paper},
                                                     {"direct", br::Method::Direct},
                                                     {"weyrich2007", br::Method::Weyrich2007},
                                                     {"sun2009", br::Method::Sun2009},
                                                     {"schuller2014", br::Method::Schuller2014},
                                                     {"ji2014", br::Method::Ji2014}};
  o.method = methods.at(cmd.method);
  o.depth_filter = cmd.filter;
  o.weyrich = cmd.weyrich;
  o.sun = cmd.sun;
  o.schuller = cmd.schuller;
  o.schuller.depth_order = !cmd.schuller_no_order;
  o.ji = cmd.ji;
  o.ji.outline = cmd.ji_outline == "free" ? br::Ji2014Outline::Free : br::Ji2014Outline::Zero;
  o.sun.windows.clear();
  for (const std::string& part : split_list(cmd.sun_windows)) {
    try {
      o.sun.windows.push_back(br::parse_fraction(part));
    } catch (const br::InvalidInputError&) {
      throw br::InvalidInputError("--sun-windows takes fractions such as 1/8,1/4,1/2, not '" +
                                  cmd.sun_windows + "'");
    }
  }
  o.cutout = cmd.cutout;
  o.diagonal = cmd.diagonal == "falling" ? br::GridDiagonal::Falling : br::GridDiagonal::Rising;
  o.triangulation = cmd.triangulation == "delaunay" ? br::ErrorMeshTriangulation::Delaunay
                                                    : br::ErrorMeshTriangulation::DataDependent;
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
  o.params.energy = br::parse_energy(cmd.energy);
  o.params.facet_target =
      cmd.facet_target == "pixels" ? br::FacetTarget::Pixels : br::FacetTarget::Vertices;
  const std::map<std::string, br::SolverKind> solvers = {{"auto", br::SolverKind::Auto},
                                                         {"mg", br::SolverKind::Multigrid},
                                                         {"dct", br::SolverKind::Dct},
                                                         {"direct", br::SolverKind::Direct}};
  o.params.solver = solvers.at(cmd.solver);
  o.scale.height = cmd.height.value_or(0.0);
  o.scale.width_mm = cmd.width_mm.value_or(0.0);
  o.solid = cmd.solid;
  o.base = cmd.base.value_or(0.0);
  o.origin = cmd.origin == "bottom"   ? br::Origin::Bottom
             : cmd.origin == "top"    ? br::Origin::Top
             : cmd.origin == "center" ? br::Origin::Center
                                      : br::Origin::Image;
  if (o.base > 0 && !o.solid) throw br::InvalidInputError("--base only makes sense with --solid");
  // With --report the adaptive relief's cost is stated against full resolution (one more
  // solve) unless --no-compare-full.
  o.compare_with_full = o.mesh == br::MeshMode::Adaptive &&
                        (cmd.compare_full || (!cmd.report.empty() && !cmd.no_compare_full));
  o.keep_density = !cmd.save_density.empty();
  o.measure_appearance = !cmd.report.empty();
  // Only the heightmap and the triangulation picture are made from the planar mesh.
  o.keep_planar_mesh = !cmd.heightmap.empty() || !cmd.save_triangulation.empty();
  br::apply_front_end_defaults(o, output_units(cmd) == "mm");
  return o;
}

// The input as the library takes it: a normal image or a depth image, read, or rendered when
// the input is a 3D model.
struct Input {
  bool is_depth = false;
  bool is_model = false;  // schuller2014: the model itself goes to the library
  br::ReliefMesh model;
  br::NormalImage normals;
  br::DepthImage depth;
  br::LoadReport loaded;
  br::DepthLoadReport depth_loaded;
  std::vector<std::uint32_t> layers;  // --layers
  double seconds = 0;
  // What was decided on reading, said once the input has passed the checks that need it.
  std::vector<std::string> notes;
};

// --layers, read once the input's size is known, before any note so that a bad one is one line.
void read_layers(const ReliefCommand& cmd, Input& in, int width, int height) {
  if (!cmd.layers.empty())
    in.layers = br::load_label_image(cmd.layers, width, height, cmd.max_pixels);
}

bool is_depth_method(const ReliefCommand& cmd) {
  return cmd.method != "paper" && cmd.method != "ji2014";
}

// schuller2014 deforms the model itself: read, not rendered.
Input read_model_to_deform(const ReliefCommand& cmd, Progress& progress) {
  if (!br::is_model_path(cmd.input))
    throw br::InvalidInputError("--method schuller2014 deforms a 3D model; '" + cmd.input +
                                "' is an image (give an OBJ, PLY, STL, OFF or glTF model)");
  if (cmd.input_kind != "auto" || cmd.invert || cmd.depth_scale != 0 ||
      cmd.filter.blur_sigma != 0 || cmd.filter.gamma != 1)
    throw br::InvalidInputError(
        "--input, --invert, --depth-scale, --blur and --gamma do not apply to schuller2014");
  Input in;
  progress.begin("load");
  in.model = br::read_mesh(cmd.input);
  in.seconds = progress.end();
  in.is_model = true;
  in.is_depth = true;  // its relief is meshed from the deformed model's depth
  in.depth_loaded.background_from = "render";
  in.depth_loaded.depth_scale = 1;
  in.depth_loaded.depth_scale_from = "rendered from the deformed model: heights in pixels";
  return in;
}

// A 3D model for the other methods: its normals or, for a depth method or --input depth, its
// depth, rendered from the view asked for.
Input render_model_input(const ReliefCommand& cmd, Progress& progress) {
  if (cmd.invert || cmd.depth_scale != 0)
    throw br::InvalidInputError("--invert and --depth-scale are for depth image files");
  if (cmd.background != "auto" || !cmd.mask.empty())
    throw br::InvalidInputError(
        "--background and --mask are for image inputs; a model's background is what the "
        "render does not hit");
  Input in;
  in.is_depth = cmd.input_kind == "depth" || (cmd.input_kind == "auto" && is_depth_method(cmd));
  if (!in.is_depth && (cmd.filter.blur_sigma != 0 || cmd.filter.gamma != 1))
    throw br::InvalidInputError("--blur and --gamma are for depth inputs (--input depth)");
  progress.begin("render");
  const br::RenderedModel rendered =
      br::render_model(br::read_mesh(cmd.input), render_options(cmd.view));
  in.seconds = progress.end();
  const std::size_t seen = static_cast<std::size_t>(
      std::count(rendered.image.foreground.begin(), rendered.image.foreground.end(), 1));
  if (seen == 0) throw br::InvalidInputError("the model is not in view");
  read_layers(cmd, in, rendered.image.width, rendered.image.height);
  if (in.is_depth) {
    in.depth = br::depth_image_of(rendered);
    in.depth_loaded.background_from = "render";
    in.depth_loaded.foreground_pixels = seen;
    in.depth_loaded.depth_scale = 1;
    in.depth_loaded.depth_scale_from = "rendered: heights in pixels";
  } else {
    in.normals = rendered.image;
    in.loaded.background_from = "render";
    in.loaded.normal_y_decision = "up (rendered from the model)";
    in.loaded.foreground_pixels = seen;
  }
  return in;
}

Input read_depth_file(const ReliefCommand& cmd, const br::ImageFile& file) {
  Input in;
  in.is_depth = true;
  br::DepthLoadOptions load;
  load.background = br::parse_background(cmd.background);
  load.mask_path = cmd.mask;
  load.max_pixels = cmd.max_pixels;
  load.invert = cmd.invert;
  load.depth_scale = cmd.depth_scale;
  in.depth = file.depth_image(load, &in.depth_loaded);
  read_layers(cmd, in, in.depth.width, in.depth.height);
  in.notes.push_back("background: " + in.depth_loaded.background_decision);
  in.notes.push_back("depth: background from " + in.depth_loaded.background_from + "; scale " +
                     std::to_string(in.depth_loaded.depth_scale) + " px per unit (" +
                     in.depth_loaded.depth_scale_from + ")");
  if (in.depth_loaded.distance_channel)
    in.notes.push_back(std::string("depth: the OpenEXR Z channel, a distance: read as ") +
                       (cmd.invert ? "larger = nearer (--invert)" : "smaller = nearer"));
  for (const std::string& warning : in.depth_loaded.warnings)
    in.notes.push_back("warning: " + warning);
  return in;
}

Input read_normal_file(const ReliefCommand& cmd, const br::ImageFile& file) {
  Input in;
  br::LoadOptions load;
  load.background = br::parse_background(cmd.background);
  load.normal_y = cmd.normal_y == "up"     ? br::NormalY::Up
                  : cmd.normal_y == "down" ? br::NormalY::Down
                                           : br::NormalY::Auto;
  load.mask_path = cmd.mask;
  load.max_pixels = cmd.max_pixels;
  in.normals = file.normal_image(load, &in.loaded);
  read_layers(cmd, in, in.normals.width, in.normals.height);
  in.notes.push_back("background: " + in.loaded.background_decision);
  for (const std::string& warning : in.loaded.warnings) in.notes.push_back("warning: " + warning);
  in.notes.push_back("normal y: " + in.loaded.normal_y_decision);
  if (in.loaded.repaired_pixels > 0)
    in.notes.push_back("repaired " + std::to_string(in.loaded.repaired_pixels) +
                       " invalid normals");
  return in;
}

// One of the four above, by the method and what the input is (a model; a 1-channel image is a
// depth unless --input says otherwise).
Input read_input(const ReliefCommand& cmd, Progress& progress) {
  if (cmd.method == "schuller2014") return read_model_to_deform(cmd, progress);
  if (br::is_model_path(cmd.input)) return render_model_input(cmd, progress);
  // Decoded once, then read as what it holds (the load stage times both).
  progress.begin("load");
  const br::ImageFile file(cmd.input, cmd.max_pixels);
  const bool is_depth = cmd.input_kind == "depth" ||
                        (cmd.input_kind == "auto" && file.kind() == br::ImageKind::Depth);
  if (!is_depth && is_depth_method(cmd))
    throw br::InvalidInputError("--method " + cmd.method + " needs a depth image; '" + cmd.input +
                                "' is read as normals (--input depth reads it as depth)");
  if (!is_depth &&
      (cmd.invert || cmd.depth_scale != 0 || cmd.filter.blur_sigma != 0 || cmd.filter.gamma != 1))
    throw br::InvalidInputError(
        "--invert, --depth-scale, --blur and --gamma are for depth images; '" + cmd.input +
        "' is read as normals (--input depth reads it as depth)");
  Input in = is_depth ? read_depth_file(cmd, file) : read_normal_file(cmd, file);
  in.seconds = progress.end();
  return in;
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

}  // namespace

int run_relief(const ReliefCommand& cmd) {
  validate_command(cmd);
  br::ReliefOptions options = relief_options(cmd);
  br::validate(options);
  if (options.mesh == br::MeshMode::Adaptive && options.levels.size() > 1 &&
      (is_stdout(cmd.output) || is_stdout(cmd.report)))
    throw br::InvalidInputError(
        "--k lists write one file per level; standard output ('-') takes one");
  OutputFiles files({cmd.input, cmd.mask, cmd.layers});
  declare_outputs(cmd, options, files);
  files.remove_stale();
  Progress progress(cmd.quiet);
  options.progress = progress.callback();
  const auto start = Clock::now();

  Input input = read_input(cmd, progress);
  options.ji.layers = std::move(input.layers);
  // Small images on one thread unless told otherwise: starting the second thread and its
  // spinning between parallel stages cost more than they save below about 128 x 128 pixels
  // (64 x 64: 22-26 ms on two threads, 17-20 ms on one; 256 x 256: 74 against 79 ms). The
  // results do not depend on it.
  constexpr std::size_t kOneThreadBelow = std::size_t{1} << 14;
  const std::size_t pixels = input.is_model   ? 0
                             : input.is_depth ? input.depth.pixel_count()
                                              : input.normals.pixel_count();
  struct ThreadCount {  // this run's; the next input of a batch starts from the process's
    int before = omp_get_max_threads();
    ~ThreadCount() { omp_set_num_threads(before); }
  } restore;
  if (!cmd.threads_given && !std::getenv("OMP_NUM_THREADS") && pixels > 0 &&
      pixels < kOneThreadBelow)
    omp_set_num_threads(1);
  // Refused from the image alone before anything is said, so that a refusal is one line.
  if (input.is_depth)
    br::validate(options, input.depth);
  else
    br::validate(options, input.normals);
  // A model for schuller2014 goes to the library whole (its image is rendered there): no image
  // to estimate from here.
  if (!input.is_model && input.is_depth) {
    require_memory(cmd, options, input.depth.width, input.depth.height, input.depth.foreground);
  } else if (!input.is_model) {
    const std::size_t need = require_memory(cmd, options, input.normals.width, input.normals.height,
                                            input.normals.foreground);
    if (options.mesh == br::MeshMode::Full && options.method == br::Method::Paper)
      fault_in_heap(full_resolution_first_touches(options, need), omp_get_max_threads());
  }
  for (const std::string& note : input.notes) progress.note(note);
  if (!cmd.width_mm && output_units(cmd) == "mm")
    progress.note("units: mm, " + number(br::kDefaultWidthMm) + " mm wide (" +
                  (cmd.units.empty() ? "the default for " + format_name(mesh_format(cmd))
                                     : std::string("--units mm")) +
                  "; --width-mm sets the width, --units px keeps pixels)");
  br::ReliefResult result =
      input.is_model   ? br::make_relief(input.model, render_options(cmd.view), options)
      : input.is_depth ? br::make_relief(input.depth, options)
      // Given away unless the triangulation picture draws over it: 12 bytes a pixel less at the
      // solve.
      : cmd.save_triangulation.empty() ? br::make_relief(std::move(input.normals), options)
                                       : br::make_relief(input.normals, options);
  const int width = result.width, height = result.height;
  // What the outputs below do not read goes back to the system before they are written, so that
  // the page cache of a large mesh takes pages that are still backed instead of fresh ones: the
  // heights (only the heightmap reads them; 115 MB at 4096 px) and the heap's free blocks (the
  // solve's, 0.4 GB there).
  if (cmd.heightmap.empty())
    for (br::ReliefLevel& level : result.levels) level.heights = Eigen::VectorXd();
  release_free_heap();

  if (!cmd.save_features.empty())
    files.write(cmd.save_features, [&](std::ostream& out) {
      br::write_mask_picture(out, width, height, result.features.feature);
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
    context.load = input.loaded;
    if (input.is_depth) context.depth_load = input.depth_loaded;
    context.output_path = with_suffix(cmd.output, suffix);
    context.seconds_before = {{"load", input.seconds}};
    if (!cmd.save_density.empty())
      files.write(with_suffix(cmd.save_density, suffix), [&](std::ostream& out) {
        br::write_field_picture(out, width, height, level.density);
      });
    if (!cmd.heightmap.empty())
      context.bytes_written.emplace_back(
          "heightmap", files.write(with_suffix(cmd.heightmap, suffix), [&](std::ostream& out) {
            context.heightmap_z_white =
                level.z_scale * br::write_heightmap(out, level, width, height);
          }));
    if (!cmd.save_triangulation.empty())
      files.write(with_suffix(cmd.save_triangulation, suffix), [&](std::ostream& out) {
        // A depth input is drawn over the normals its relief was measured against.
        br::write_triangulation_picture(
            out,
            input.is_model ? br::render_model(input.model, render_options(cmd.view)).image
            : input.is_depth
                ? br::normals_from_depth(br::filter_depth(input.depth, options.depth_filter))
                : input.normals,
            level.planar);
      });
    const br::MeshFormat format = mesh_format(cmd);
    context.bytes_written.emplace_back(
        "mesh", files.write(context.output_path,
                            [&](std::ostream& out) { br::write_mesh(out, level.relief, format); }));
    summary.push_back(mesh_summary(shown(context.output_path), level));
    for (const std::string* path : {&cmd.heightmap, &cmd.preview, &cmd.report})
      if (!path->empty()) summary.push_back("wrote " + shown(with_suffix(*path, suffix)));
    if (!cmd.preview.empty())
      context.bytes_written.emplace_back(
          "preview", files.write(with_suffix(cmd.preview, suffix), [&](std::ostream& out) {
            br::write_mesh_preview(
                out, level.relief,
                br::relief_preview_view(cmd.preview_oblique, std::max(width, height)));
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

Command add_relief_command(CLI::App& app) {
  auto cmd_ptr = std::make_shared<ReliefCommand>();
  ReliefCommand& cmd = *cmd_ptr;
  CLI::App* relief =
      app.add_subcommand("relief", "Build a relief mesh from a normal image or a depth image");
  relief
      ->add_option("INPUT", cmd.input,
                   "Normal image or depth image: PNG (8/16-bit), TIFF or OpenEXR; or a 3D model")
      ->required();
  relief
      ->add_option("-o,--output", cmd.output,
                   "Output mesh: .stl (binary), .3mf, .ply (binary) or .obj; - = standard output "
                   "(--format)")
      ->required();
  add_relief_options(relief, cmd);
  return {relief, [cmd_ptr, relief] {
            note_given_options(*relief, *cmd_ptr);
            return run_relief(*cmd_ptr);
          }};
}

std::shared_ptr<ReliefCommand> make_relief_command() { return std::make_shared<ReliefCommand>(); }

void note_given_options(const CLI::App& app, ReliefCommand& cmd) {
  for (const char* name :
       {"--k", "--density-scale", "--cvt-iterations", "--seed", "--canny-low", "--canny-high",
        "--save-features", "--save-density", "--compare-full", "--facet-target"})
    if (app.count(name) > 0) cmd.adaptive_options_given = true;
  cmd.threads_given = app.count("--threads") > 0;
}

int run_relief_for(const ReliefCommand& base, const std::string& input, const std::string& output,
                   const std::string& report) {
  ReliefCommand cmd = base;
  cmd.input = input;
  cmd.output = output;
  cmd.report = report;
  return run_relief(cmd);
}

std::vector<std::string> single_path_options(const ReliefCommand& cmd) {
  std::vector<std::string> given;
  for (const auto& [path, flag] : {std::pair{&cmd.mask, "--mask"},
                                   {&cmd.heightmap, "--heightmap"},
                                   {&cmd.preview, "--preview"},
                                   {&cmd.report, "--report"},
                                   {&cmd.save_features, "--save-features"},
                                   {&cmd.save_density, "--save-density"},
                                   {&cmd.save_triangulation, "--save-triangulation"}})
    if (!path->empty()) given.emplace_back(flag);
  return given;
}

std::string mesh_extension(const ReliefCommand& cmd) {
  return cmd.format.empty() ? ".stl" : "." + cmd.format;
}

bool is_quiet(const ReliefCommand& cmd) { return cmd.quiet; }

void add_relief_options(CLI::App* relief, ReliefCommand& cmd) {
  relief
      ->add_option("--format", cmd.format,
                   "Mesh format of -o - (standard output) and of batch's outputs: stl (binary, the "
                   "default), ply (binary), obj or 3mf; with a file, its extension decides")
      ->check(CLI::IsMember({"stl", "ply", "obj", "3mf"}));
  relief
      ->add_option("--normal-y", cmd.normal_y,
                   "Green channel: up (OpenGL), down (DirectX), auto (decided from the data)")
      ->check(CLI::IsMember({"up", "down", "auto"}))
      ->capture_default_str();
  relief->add_option("--mask", cmd.mask, "Mask image: nonzero = object (overrides alpha)");
  add_background_option(relief, cmd.background);
  relief
      ->add_option("--input", cmd.input_kind,
                   "What INPUT holds: normals, depth, or auto (1-channel images, and RGB with "
                   "R = G = B, are depth; 3-channel ones normals; a model renders depth for "
                   "the depth methods)")
      ->check(CLI::IsMember({"auto", "normals", "depth"}))
      ->capture_default_str();
  relief
      ->add_option("--method", cmd.method,
                   "paper (this paper's: normals, mesh, global blending; on a depth input, the "
                   "depth's normals), direct (the depth is the relief), weyrich2007 (gradient "
                   "compression, Weyrich et al. 2007), sun2009 (adaptive histogram "
                   "equalisation, Sun et al. 2009), schuller2014 (a 3D model deformed along "
                   "the view rays into the relief's slab, Schuller et al. 2014) or ji2014 "
                   "(normals: Ji-style, our reading of the paper: a screened integration with a "
                   "round-to-flat style, Ji et al. 2014)")
      ->check(
          CLI::IsMember({"paper", "direct", "weyrich2007", "sun2009", "schuller2014", "ji2014"}))
      ->capture_default_str();
  relief->add_flag("--invert", cmd.invert,
                   "Depth input: smaller values are nearer (a distance image); an OpenEXR Z "
                   "channel is read as a distance already, and --invert reads it as larger = "
                   "nearer");
  relief->add_option("--depth-scale", cmd.depth_scale,
                     "Depth input: height of one grey step (integers) or unit (floats) in pixels "
                     "(default: 8/16-bit: the whole range is half the longer side; float: 1, or "
                     "values in [0,1] as integers)");
  relief->add_option(
      "--blur", cmd.filter.blur_sigma,
      "Depth input: Gaussian blur of the heights, sigma in pixels (over the object)");
  relief
      ->add_option("--gamma", cmd.filter.gamma,
                   "Depth input: heights h become top * (h / top)^G (< 1 lifts low parts)")
      ->capture_default_str();
  relief
      ->add_option(
          "--weyrich-alpha", cmd.weyrich.alpha,
          "weyrich2007: alpha, the compression C(x) = ln(1 + alpha x) / alpha of the slope x")
      ->capture_default_str();
  relief
      ->add_option(
          "--weyrich-tau", cmd.weyrich.tau,
          "weyrich2007: tau, the silhouette threshold: steeper slopes are removed (default: "
          "our choice; the paper gives none)")
      ->capture_default_str();
  relief
      ->add_option("--weyrich-step", cmd.weyrich.silhouette_step,
                   "weyrich2007: slope left at a silhouette, 0 = none (our reading of the paper)")
      ->capture_default_str();
  relief
      ->add_option("--weyrich-sigma", cmd.weyrich.unsharp_sigma,
                   "weyrich2007: unsharp mask's blur, pixels (our reading of the paper)")
      ->capture_default_str();
  relief
      ->add_option("--weyrich-gain", cmd.weyrich.unsharp_gain,
                   "weyrich2007: unsharp mask's gain, 0 = off (our reading of the paper)")
      ->capture_default_str();
  relief
      ->add_option("--sun-windows", cmd.sun_windows,
                   "sun2009: window sizes, fractions of the longer side, averaged; >= 1 = the "
                   "whole image (our reading of the paper)")
      ->capture_default_str();
  relief
      ->add_option("--sun-clip", cmd.sun.clip,
                   "sun2009: bins limited to c x the mean: 1 = linear, 0 = none (our reading of "
                   "the paper)")
      ->capture_default_str();
  relief
      ->add_option("--sun-bins", cmd.sun.bins, "sun2009: histogram bins (our reading of the paper)")
      ->capture_default_str();
  relief
      ->add_option("--sun-weight", cmd.sun.weight_power,
                   "sun2009: gradient weight (slope + 0.05)^p, 0 = unit weights (our reading of "
                   "the paper)")
      ->capture_default_str();
  relief->add_option("--schuller-thickness", cmd.schuller.height,
                     "schuller2014: slab thickness in pixels of the view (default: --height if "
                     "given, else 4% of --size)");
  relief
      ->add_option("--schuller-distance", cmd.schuller.view_distance,
                   "schuller2014: viewpoint distance in bounding radii, 0 = orthographic")
      ->capture_default_str();
  relief
      ->add_option("--schuller-occluded", cmd.schuller.occluded_weight,
                   "schuller2014: weight of vertices the view does not see")
      ->capture_default_str();
  relief->add_flag("--schuller-no-order", cmd.schuller_no_order,
                   "schuller2014: no depth-order constraints");
  relief
      ->add_option("--sun-height", cmd.sun.height,
                   "sun2009: relief height in pixels (0 = 4% of the longer side)")
      ->capture_default_str();
  relief
      ->add_option("--ji-style", cmd.ji.style,
                   "ji2014: style from 0 (round: pure integration) to 1 (flat: each layer pulled "
                   "to a plate; screening length N^(1-style) px, N the longer side) (Ji-style, "
                   "our reading of the paper)")
      ->capture_default_str();
  relief
      ->add_option("--ji-alpha", cmd.ji.alpha,
                   "ji2014: slope compression ln(1 + alpha x) / alpha, 0 = off (Ji-style, our "
                   "reading of the paper)")
      ->capture_default_str();
  relief
      ->add_option("--ji-height", cmd.ji.target_height,
                   "ji2014: target height, the highest point as a fraction of the longer side; 0 "
                   "= as integrated (Ji-style, our reading of the paper)")
      ->capture_default_str();
  relief
      ->add_option("--ji-max-slope", cmd.ji.max_slope,
                   "ji2014: normals clamped to this slope (11.43: n_z >= cos 85 degrees)")
      ->capture_default_str();
  relief
      ->add_option("--ji-outline", cmd.ji_outline,
                   "ji2014: zero (the relief meets the ground at 0 on its outline) or free (the "
                   "object integrated alone, its lowest point at 0) (Ji-style, our reading of the "
                   "paper)")
      ->check(CLI::IsMember({"zero", "free"}))
      ->capture_default_str();
  relief
      ->add_option("--ji-outline-step", cmd.ji.outline_step,
                   "ji2014: slope left across the outline, 0 = none (Ji-style, our reading of the "
                   "paper)")
      ->capture_default_str();
  relief
      ->add_option("--ji-layer-step", cmd.ji.layer_step,
                   "ji2014: slope left across a layer boundary, 0 = none (Ji-style, our reading "
                   "of the paper)")
      ->capture_default_str();
  relief->add_option("--layers", cmd.layers,
                     "ji2014: label image of the layers (same size as INPUT; each distinct value "
                     "or colour is one layer)");
  relief
      ->add_option("--mesh", cmd.mesh,
                   "adaptive (the paper's feature-aware resampling), full (pixel grid) or error "
                   "(full solve, then the smallest mesh for --max-error or --triangles); default: "
                   "error within 0.2% of the height, or adaptive when an option only it uses is "
                   "given (--k, --density-scale, --cvt-iterations, --seed, --canny-*, "
                   "--save-features, --save-density, --compare-full, --facet-target)")
      ->check(CLI::IsMember({"adaptive", "full", "error"}));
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
      ->add_option("--triangulation", cmd.triangulation,
                   "With --mesh error: data (diagonals that fit the heights best: fewest "
                   "triangles; the default) or delaunay (best-shaped triangles, about 20% more)")
      ->check(CLI::IsMember({"data", "delaunay"}));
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
  relief
      ->add_option("--origin", cmd.origin,
                   "Where coordinates start: image (pixel centres from half a pixel, z = 0 on the "
                   "background), or x, y from 0 and z = 0 at the bottom (of the solid), the top "
                   "or the center")
      ->check(CLI::IsMember({"image", "bottom", "top", "center"}))
      ->capture_default_str();
  relief->add_option("--base", cmd.base,
                     "With --solid: thickness under the lowest point (default 5% of width)");
  relief->add_option("--heightmap", cmd.heightmap,
                     "Also write a 16-bit greyscale PNG heightmap (CAM)");
  relief->add_option("--preview", cmd.preview,
                     "Also write a shaded PNG picture of the relief (as written: units, solid)");
  relief->add_flag("--oblique", cmd.preview_oblique,
                   "Preview from an oblique view that shows the height");
  relief->add_option("--report", cmd.report,
                     "Write figures and stage times as JSON (- = standard output)");
  relief->add_option("--max-pixels", cmd.max_pixels, "Refuse larger images")->capture_default_str();
  relief->add_option(
      "--max-memory", cmd.max_memory,
      "Refuse images whose relief is estimated to need more memory than this (bytes, "
      "or with K, M, G; default: the memory available)");
  add_view_options(relief, cmd.view);
  relief->add_flag("-q,--quiet", cmd.quiet, "No progress or notes on stderr");
}

}  // namespace basrelief::cli
