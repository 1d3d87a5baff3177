// The basrelief command line: options in, one library call, files out, exit codes.
// No algorithm lives here (the stages meet in the library's pipeline.h). Errors become one line
// on stderr and an exit code: 0 done, 2 bad input or unwritable output, 3 the solver failed,
// 1 anything unexpected.

#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "basrelief/export.h"
#include "basrelief/io.h"
#include "basrelief/pipeline.h"
#include "basrelief/render.h"
#include "basrelief/report.h"

namespace br = basrelief;
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// Stage lines and a progress bar on stderr when it is a terminal, unless --quiet; fed by the
// library's progress callbacks and by the CLI's own stages (load, write).
class Progress {
 public:
  explicit Progress(bool quiet) : show_(!quiet && ::isatty(STDERR_FILENO)), quiet_(quiet) {}

  // The library's callback: a stage at fraction 0 starts, at 1 ends; in between, the bar moves.
  void operator()(const std::string& stage, double fraction) {
    if (!show_) return;
    const auto now = Clock::now();
    if (fraction <= 0) {
      started_[stage] = now;
      draw(stage, 0);
    } else if (fraction >= 1) {
      const auto it = started_.find(stage);
      const double s = it == started_.end() ? 0.0 : seconds_since(it->second);
      std::fprintf(stderr, "\r\033[K%s: %.2f s\n", stage.c_str(), s);
      last_draw_ = {};
    } else if (now - last_draw_ > std::chrono::milliseconds(100)) {
      draw(stage, fraction);
    }
  }
  br::ProgressCallback callback() {
    if (!show_) return {};
    return [this](const std::string& stage, double fraction) { (*this)(stage, fraction); };
  }
  void begin(const std::string& stage) {
    start_ = Clock::now();
    (*this)(stage, 0.0);
    stage_ = stage;
  }
  double end() {
    (*this)(stage_, 1.0);
    return seconds_since(start_);
  }
  // Information the user should see even when piped (decisions made for them).
  void note(const std::string& text) const {
    if (!quiet_) std::fprintf(stderr, "%s\n", text.c_str());
  }

 private:
  void draw(const std::string& stage, double fraction) {
    last_draw_ = Clock::now();
    const int width = 30, filled = static_cast<int>(fraction * width + 0.5);
    std::fprintf(stderr, "\r\033[K%s [%s%s] %3d%%", stage.c_str(), std::string(filled, '#').c_str(),
                 std::string(width - filled, ' ').c_str(), static_cast<int>(fraction * 100 + 0.5));
    std::fflush(stderr);
  }
  bool show_, quiet_;
  std::map<std::string, Clock::time_point> started_;
  Clock::time_point last_draw_{}, start_{};
  std::string stage_;
};

struct ReliefCommand {
  std::string input, output, mask, heightmap, preview, report;
  std::string save_features, save_density, save_triangulation;
  std::string normal_y = "auto", energy = "gradient", solver = "auto", diagonal = "rising";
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
  std::size_t max_pixels = std::size_t{1} << 24;
  // Rendering, when INPUT is a 3D model.
  int size = 1024;
  std::string view = "front";
  std::optional<double> azimuth, elevation;
  std::vector<double> up;
  bool flat = false;
  bool preview_oblique = false;
};

// The flag of each library option name (InvalidInputError::parameter()).
std::string flag_of(const std::string& parameter) {
  static const std::map<std::string, std::string> flags = {
      {"beta", "--beta"},
      {"delta", "--delta"},
      {"max_slope", "--max-slope"},
      {"density_scale", "--density-scale"},
      {"cvt_iterations", "--cvt-iterations"},
      {"levels", "--k"},
      {"triangles", "--triangles"},
      {"max_error", "--max-error"},
      {"scale.height", "--height"},
      {"scale.width_mm", "--width-mm"},
      {"base", "--base"},
      {"max_pixels", "--max-pixels"},
      {"size", "--size"},
      {"up", "--up"},
      {"view", "--view"},
      {"mesh", "--mesh"},
      {"canny_low", "--canny-low"},
      {"canny_high", "--canny-high"},
  };
  const auto it = flags.find(parameter);
  return it == flags.end() ? std::string() : it->second;
}

// The view of a preview: straight on, or oblique from below-left so the height shows (Fig. 8f).
br::RenderOptions preview_view(bool oblique, int size) {
  br::RenderOptions view;
  view.size = size;
  view.margin = 0.02;
  // Facet normals: smooth ones would blend the plaque's top with its walls across the large
  // background triangles; the relief's own triangles are small enough to look smooth.
  view.flat = true;
  if (oblique) {
    view.use_angles = true;
    view.azimuth_deg = -20;
    view.elevation_deg = -50;
  }
  return view;
}

struct RenderCommand {
  std::string input, output, depth, mask;
  int bits = 16;
  bool quiet = false;
};

br::RenderOptions render_options(const ReliefCommand& cmd) {
  br::RenderOptions o;
  o.size = cmd.size;
  o.view = cmd.view;
  o.flat = cmd.flat;
  if (!cmd.up.empty()) {
    if (cmd.up.size() != 3 || !(Eigen::Vector3d(cmd.up[0], cmd.up[1], cmd.up[2]).norm() > 0))
      throw br::InvalidInputError("--up takes three numbers, not all zero, such as 0,0,1");
    o.up = Eigen::Vector3d(cmd.up[0], cmd.up[1], cmd.up[2]);
  }
  if (cmd.azimuth || cmd.elevation) {
    o.use_angles = true;
    o.azimuth_deg = cmd.azimuth.value_or(0.0);
    o.elevation_deg = cmd.elevation.value_or(0.0);
  }
  return o;
}

void require_writable(const std::string& path, const std::string& what) {
  const fs::path p(path);
  const fs::path folder = p.has_parent_path() ? p.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(folder, ec))
    throw br::IOError("cannot write " + what + " '" + path + "': folder '" + folder.string() +
                      "' does not exist");
  if (fs::is_directory(p, ec))
    throw br::IOError("cannot write " + what + " '" + path + "': it is a folder");
}

std::string lower_ext(const std::string& path) {
  std::string e = fs::path(path).extension().string();
  for (auto& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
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

// What only the command line can get wrong: paths, extensions, flags that contradict.
void validate_command(const ReliefCommand& cmd) {
  if (!br::is_mesh_extension(cmd.output))
    throw br::InvalidInputError("output '" + cmd.output +
                                "' has no known mesh extension (use .stl, .ply or .obj)");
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
  std::error_code ec;
  for (const std::string* out : {&cmd.output, &cmd.heightmap, &cmd.preview, &cmd.report,
                                 &cmd.save_features, &cmd.save_density, &cmd.save_triangulation})
    if (!out->empty() && fs::exists(cmd.input, ec) && fs::equivalent(cmd.input, *out, ec))
      throw br::InvalidInputError("output '" + *out + "' would overwrite the input");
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
  const std::map<std::string, br::SolverKind> solvers = {{"auto", br::SolverKind::Auto},
                                                         {"mg", br::SolverKind::Multigrid},
                                                         {"dct", br::SolverKind::Dct},
                                                         {"direct", br::SolverKind::Direct}};
  o.params.solver = solvers.at(cmd.solver);
  o.scale.height = cmd.height.value_or(0.0);
  o.scale.width_mm = cmd.width_mm.value_or(0.0);
  o.solid = cmd.solid;
  o.base = cmd.base.value_or(0.0);
  if (o.base > 0 && !o.solid) throw br::InvalidInputError("--base only makes sense with --solid");
  // With --report the adaptive relief's cost is stated against full resolution (one more
  // solve) unless --no-compare-full.
  o.compare_with_full = o.mesh == br::MeshMode::Adaptive &&
                        (cmd.compare_full || (!cmd.report.empty() && !cmd.no_compare_full));
  o.keep_density = !cmd.save_density.empty();
  return o;
}

// The normal image of the input: read, or rendered when the input is a 3D model.
br::NormalImage input_image(const ReliefCommand& cmd, Progress& progress, br::LoadReport& loaded,
                            double& seconds) {
  br::NormalImage image;
  if (br::is_model_path(cmd.input)) {
    progress.begin("render");
    image = br::render_model(br::read_mesh(cmd.input), render_options(cmd)).image;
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

int run_relief(const ReliefCommand& cmd) {
  validate_command(cmd);
  br::ReliefOptions options = relief_options(cmd);
  br::validate(options);
  Progress progress(cmd.quiet);
  options.progress = progress.callback();
  const auto start = Clock::now();

  br::LoadReport loaded;
  double load_seconds = 0;
  const br::NormalImage image = input_image(cmd, progress, loaded, load_seconds);
  const br::ReliefResult result = br::make_relief(image, options);

  if (!cmd.save_features.empty())
    br::write_mask_picture(cmd.save_features, image.width, image.height, result.features.feature);
  for (std::size_t i = 0; i < result.levels.size(); ++i) {
    const br::ReliefLevel& level = result.levels[i];
    const std::string suffix = level.name.empty() ? "" : "-k" + level.name;
    progress.begin("write");
    const auto write_start = Clock::now();
    br::ReportContext context;
    context.input_path = cmd.input;
    context.load = loaded;
    context.output_path = with_suffix(cmd.output, suffix);
    context.seconds_before = {{"load", load_seconds}};
    if (!cmd.save_density.empty())
      br::write_field_picture(with_suffix(cmd.save_density, suffix), image.width, image.height,
                              level.density);
    const std::string heightmap = with_suffix(cmd.heightmap, suffix);
    if (!heightmap.empty()) {
      br::write_heightmap(heightmap, br::lift(level.planar, level.heights), image.width,
                          image.height);
      context.bytes_written.emplace_back("heightmap", fs::file_size(heightmap));
    }
    if (!cmd.save_triangulation.empty())
      br::write_triangulation_picture(with_suffix(cmd.save_triangulation, suffix), image,
                                      level.planar);
    context.bytes_written.emplace_back("mesh", br::write_mesh(context.output_path, level.relief));
    const std::string preview = with_suffix(cmd.preview, suffix);
    if (!preview.empty()) {
      br::write_mesh_preview(
          preview, level.relief,
          preview_view(cmd.preview_oblique, std::max(image.width, image.height)));
      context.bytes_written.emplace_back("preview", fs::file_size(preview));
    }
    progress.end();
    context.seconds_after = {{"write", seconds_since(write_start)},
                             {"total", seconds_since(start)}};
    if (!cmd.report.empty())
      br::write_text_file(with_suffix(cmd.report, suffix),
                          br::relief_report_json(result, i, options, context));
  }
  return 0;
}

struct PreviewCommand {
  std::string input, output;
  bool oblique = false;
};

int run_preview(const PreviewCommand& cmd, const ReliefCommand& view) {
  if (lower_ext(cmd.output) != ".png")
    throw br::InvalidInputError("output '" + cmd.output + "' must end in .png");
  require_writable(cmd.output, "preview");
  br::RenderOptions options = render_options(view);
  if (cmd.oblique && !options.use_angles) options = preview_view(true, view.size);
  options.flat = true;
  br::write_mesh_preview(cmd.output, br::read_mesh(cmd.input), options);
  return 0;
}

int run_render(const RenderCommand& cmd, const ReliefCommand& view) {
  const std::string ext = lower_ext(cmd.output);
  if (ext != ".png" && ext != ".exr" && ext != ".tif" && ext != ".tiff")
    throw br::InvalidInputError("output '" + cmd.output + "' must end in .png, .tif or .exr");
  require_writable(cmd.output, "normal image");
  if (!cmd.depth.empty()) {
    const std::string d = lower_ext(cmd.depth);
    if (d != ".png" && d != ".exr")
      throw br::InvalidInputError("--depth '" + cmd.depth + "' must end in .png or .exr");
    require_writable(cmd.depth, "depth image");
  }
  if (!cmd.mask.empty()) {
    if (lower_ext(cmd.mask) != ".png")
      throw br::InvalidInputError("--mask '" + cmd.mask + "' must end in .png");
    require_writable(cmd.mask, "mask");
  }
  if (cmd.bits != 8 && cmd.bits != 16) throw br::InvalidInputError("--bits must be 8 or 16");
  Progress progress(cmd.quiet);
  progress.begin("read");
  const br::ReliefMesh model = br::read_mesh(cmd.input);
  progress.end();
  progress.begin("render");
  const br::RenderedModel rendered = br::render_model(model, render_options(view));
  progress.end();
  if (std::count(rendered.image.foreground.begin(), rendered.image.foreground.end(), 1) == 0)
    throw br::InvalidInputError("the model is not in view");
  br::save_normal_image(cmd.output, rendered.image, cmd.bits);
  if (!cmd.depth.empty())
    br::write_depth_image(cmd.depth, rendered.image.width, rendered.image.height, rendered.depth,
                          rendered.image.foreground);
  if (!cmd.mask.empty())
    br::write_mask_picture(cmd.mask, rendered.image.width, rendered.image.height, [&] {
      std::vector<std::uint8_t> background(rendered.image.foreground.size());
      for (std::size_t i = 0; i < background.size(); ++i)
        background[i] = !rendered.image.foreground[i];
      return background;  // write_mask_picture draws set pixels black
    }());
  return 0;
}

}  // namespace

// Page faults are the largest single cost of a million-pixel run on the VMs we measured (a
// third of all cycles; each 4 KiB page costs microseconds there). Two remedies, both for the
// process's heap:
// - keep freed memory in the heap, so a buffer freed and allocated again is not faulted twice;
// - grow the heap once, untouched, and advise the kernel to back it with transparent huge pages
//   (512 times fewer faults). Untouched pages cost no memory. Measured on the 1024 px armadillo
//   at k = 5/9, medians of interleaved runs: see the commit that added it.
// glibc's own switch for this (GLIBC_TUNABLES=glibc.malloc.hugetlb=1) is read only at start-up,
// and re-executing to set it costs a second load of our 140 shared libraries.
void prepare_heap() {
  // Blocks up to 2 GiB come from the heap and stay there when freed.
  mallopt(M_MMAP_THRESHOLD, std::numeric_limits<int>::max());
  mallopt(M_TRIM_THRESHOLD, std::numeric_limits<int>::max());
  if (std::getenv("BASRELIEF_NO_HUGEPAGES")) return;
  // 1.5 GiB of address space: what a 2048 x 2048 full-resolution run peaks at.
  constexpr std::size_t kReserve = std::size_t{3} << 29;
  void* block = std::malloc(kReserve);
  if (!block) return;
  const long page = ::sysconf(_SC_PAGESIZE);
  const auto begin =
      (reinterpret_cast<std::uintptr_t>(block) + static_cast<std::uintptr_t>(page) - 1) &
      ~(static_cast<std::uintptr_t>(page) - 1);
  const auto end = (reinterpret_cast<std::uintptr_t>(block) + kReserve) &
                   ~(static_cast<std::uintptr_t>(page) - 1);
  if (end > begin) ::madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
  std::free(block);  // stays in the heap (trim threshold above), advised, for what follows
}

int main(int argc, char** argv) {
  prepare_heap();
  CLI::App app{"basrelief: bas-relief meshes from normal images"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "basrelief 0.1.0");

  ReliefCommand cmd;
  CLI::App* relief = app.add_subcommand("relief", "Build a relief mesh from a normal image");
  relief->add_option("INPUT", cmd.input, "Normal image: PNG (8/16-bit), TIFF or OpenEXR")
      ->required();
  relief->add_option("-o,--output", cmd.output, "Output mesh: .stl (binary), .ply (binary) or .obj")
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
  auto add_view_options = [&](CLI::App* sub) {
    sub->add_option("--size", cmd.size,
                    "View (model input): pixels of the rendered image's longest side")
        ->capture_default_str();
    sub->add_option("--view", cmd.view,
                    "View (model input): front, back, left, right, top or bottom")
        ->check(CLI::IsMember({"front", "back", "left", "right", "top", "bottom"}))
        ->capture_default_str();
    sub->add_option("--azimuth", cmd.azimuth,
                    "View (model input): degrees around the up axis (0 = front, 90 = right)");
    sub->add_option("--elevation", cmd.elevation, "View (model input): degrees above the horizon");
    sub->add_flag("--flat", cmd.flat,
                  "View (model input): facet normals instead of smooth vertex normals");
    sub->add_option("--up", cmd.up,
                    "View (model input): the model's up axis, e.g. 0,0,1 (default 0,1,0)")
        ->delimiter(',')
        ->expected(3);
  };
  add_view_options(relief);
  RenderCommand render_cmd;
  CLI::App* render = app.add_subcommand("render", "Render a 3D model's camera-space normal image");
  render->add_option("MODEL", render_cmd.input, "Model: OBJ, PLY, STL, OFF, glTF/GLB")->required();
  render
      ->add_option("-o,--output", render_cmd.output, "Normal image: .png (8/16-bit), .tif or .exr")
      ->required();
  render->add_option("--depth", render_cmd.depth,
                     "Also write depth: .png (16-bit, nearest = white) or .exr");
  render->add_option("--mask", render_cmd.mask,
                     "Also write the silhouette mask as a PNG (object white)");
  render->add_option("--bits", render_cmd.bits, "Bits per channel of a PNG normal image")
      ->capture_default_str();
  render->add_flag("-q,--quiet", render_cmd.quiet, "No progress on stderr");
  add_view_options(render);
  PreviewCommand preview_cmd;
  CLI::App* preview =
      app.add_subcommand("preview", "Shaded picture of a mesh (a relief, or any model)");
  preview->add_option("MESH", preview_cmd.input, "Mesh: OBJ, PLY, STL, OFF, glTF/GLB")->required();
  preview->add_option("-o,--output", preview_cmd.output, "Picture: .png")->required();
  preview->add_flag("--oblique", preview_cmd.oblique,
                    "From below-left at 50 degrees, so the height shows");
  add_view_options(preview);
  relief->add_flag("-q,--quiet", cmd.quiet, "No progress or notes on stderr");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "basrelief: %s (see basrelief relief --help)\n", e.what());
    return 2;
  }

  try {
    if (relief->parsed()) return run_relief(cmd);
    if (render->parsed()) return run_render(render_cmd, cmd);
    if (preview->parsed()) return run_preview(preview_cmd, cmd);
  } catch (const br::SolverError& e) {
    std::fprintf(stderr, "basrelief: solver failed: %s\n", e.what());
    return 3;
  } catch (const br::InvalidInputError& e) {
    const std::string flag = flag_of(e.parameter());
    std::fprintf(stderr, "basrelief: %s%s\n", e.what(),
                 flag.empty() ? "" : (" (" + flag + ")").c_str());
    return 2;
  } catch (const br::Error& e) {
    std::fprintf(stderr, "basrelief: %s\n", e.what());
    return 2;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "basrelief: out of memory (try a smaller image)\n");
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "basrelief: internal error: %s\n", e.what());
    return 1;
  }
  return 0;
}
