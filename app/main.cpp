// The basrelief command line: parses options, runs the library's stages in order, prints.
// No algorithm lives here. Errors become one line on stderr and an exit code:
// 0 done, 2 bad input or unwritable output, 3 the solver failed, 1 anything unexpected.

#include <malloc.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "basrelief/export.h"
#include "basrelief/io.h"
#include "basrelief/reconstruct.h"
#include "basrelief/sampling.h"

namespace br = basrelief;
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

// Stage messages on stderr when it is a terminal, unless --quiet.
class Progress {
 public:
  explicit Progress(bool quiet) : show_(!quiet && ::isatty(STDERR_FILENO)), quiet_(quiet) {}
  void begin(const std::string& stage) {
    stage_ = stage;
    start_ = Clock::now();
    if (show_) std::fprintf(stderr, "\r\033[K%s ...", stage.c_str());
  }
  double end() {
    const double s = std::chrono::duration<double>(Clock::now() - start_).count();
    if (show_) std::fprintf(stderr, "\r\033[K%s: %.2f s\n", stage_.c_str(), s);
    return s;
  }
  // Information the user should see even when piped (decisions made for them).
  void note(const std::string& text) const {
    if (!quiet_) std::fprintf(stderr, "%s\n", text.c_str());
  }

 private:
  bool show_, quiet_;
  std::string stage_;
  Clock::time_point start_;
};

struct ReliefCommand {
  std::string input, output, mask, heightmap, preview, report;
  std::string normal_y = "auto", energy = "paper", solver = "auto", diagonal = "rising";
  bool full = false, cutout = false, solid = false, quiet = false;
  double beta = 0.1, delta = 15.0, max_slope = 5.0;
  std::optional<double> height, width_mm, base;
  std::size_t max_pixels = std::size_t{1} << 24;
};

void require_writable(const std::string& path, const std::string& what) {
  const fs::path p(path);
  const fs::path folder = p.has_parent_path() ? p.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(folder, ec))
    throw br::IOError("cannot write " + what + " '" + path + "': folder '" + folder.string() +
                      "' does not exist");
  if (fs::is_directory(p, ec)) throw br::IOError("cannot write " + what + " '" + path + "': it is a folder");
}

std::string lower_ext(const std::string& path) {
  std::string e = fs::path(path).extension().string();
  for (auto& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

// Everything that can be known wrong before any work is done.
void validate(const ReliefCommand& cmd) {
  if (!br::is_mesh_extension(cmd.output))
    throw br::InvalidInputError("output '" + cmd.output +
                                "' has no known mesh extension (use .stl, .ply or .obj)");
  require_writable(cmd.output, "mesh");
  if (!cmd.heightmap.empty()) {
    if (lower_ext(cmd.heightmap) != ".png")
      throw br::InvalidInputError("--heightmap '" + cmd.heightmap + "' must end in .png");
    require_writable(cmd.heightmap, "heightmap");
  }
  if (!cmd.preview.empty()) {
    if (lower_ext(cmd.preview) != ".png")
      throw br::InvalidInputError("--preview '" + cmd.preview + "' must end in .png");
    require_writable(cmd.preview, "preview");
  }
  if (!cmd.report.empty()) require_writable(cmd.report, "report");
  std::error_code ec;
  for (const std::string* out : {&cmd.output, &cmd.heightmap, &cmd.preview, &cmd.report})
    if (!out->empty() && fs::exists(cmd.input, ec) && fs::equivalent(cmd.input, *out, ec))
      throw br::InvalidInputError("output '" + *out + "' would overwrite the input");
  if (cmd.base && !cmd.solid) throw br::InvalidInputError("--base only makes sense with --solid");
  if (cmd.base && !(*cmd.base > 0)) throw br::InvalidInputError("--base must be > 0");
  if (cmd.height && !(*cmd.height > 0)) throw br::InvalidInputError("--height must be > 0");
  if (cmd.width_mm && !(*cmd.width_mm > 0)) throw br::InvalidInputError("--width-mm must be > 0");
  if (!(cmd.beta >= 0)) throw br::InvalidInputError("--beta must be >= 0");
  if (!(cmd.max_slope > 0)) throw br::InvalidInputError("--max-slope must be > 0");
  if (!std::isfinite(cmd.delta)) throw br::InvalidInputError("--delta must be a number");
  if (cmd.max_pixels == 0) throw br::InvalidInputError("--max-pixels must be > 0");
}

int run_relief(const ReliefCommand& cmd) {
  validate(cmd);
  Progress progress(cmd.quiet);
  nlohmann::ordered_json report, times;
  const auto start = Clock::now();

  br::LoadOptions load;
  load.normal_y = cmd.normal_y == "up" ? br::NormalY::Up
                  : cmd.normal_y == "down" ? br::NormalY::Down
                                           : br::NormalY::Auto;
  load.mask_path = cmd.mask;
  load.max_pixels = cmd.max_pixels;
  br::LoadReport loaded;
  progress.begin("load");
  const br::NormalImage image = br::load_normal_image(cmd.input, load, &loaded);
  times["load"] = progress.end();
  progress.note("normal y: " + loaded.normal_y_decision);
  if (loaded.repaired_pixels > 0)
    progress.note("repaired " + std::to_string(loaded.repaired_pixels) + " invalid normals");

  progress.begin("mesh");
  br::GridMeshOptions grid;
  grid.cutout = cmd.cutout;
  grid.diagonal = cmd.diagonal == "falling" ? br::GridDiagonal::Falling : br::GridDiagonal::Rising;
  const br::PlanarMesh planar = br::full_grid_mesh(image, grid);
  times["mesh"] = progress.end();

  br::ReliefParams params;
  params.beta = cmd.beta;
  params.delta = cmd.delta;
  params.max_slope = cmd.max_slope;
  params.energy = cmd.energy == "gradient" ? br::Energy::Gradient : br::Energy::Paper;
  const std::map<std::string, br::SolverKind> solvers = {{"auto", br::SolverKind::Auto},
                                                        {"mg", br::SolverKind::Multigrid},
                                                        {"dct", br::SolverKind::Dct},
                                                        {"direct", br::SolverKind::Direct}};
  params.solver = solvers.at(cmd.solver);
  progress.begin("assemble + factor");
  const br::BlendingSolver solver(planar, params);
  progress.end();
  progress.begin("solve");
  const Eigen::VectorXd heights =
      solver.solve(br::facet_target_slopes(planar, params.max_slope), params.delta);
  progress.end();
  const br::SolveReport& solved = solver.report();
  times["assemble"] = solved.assemble_seconds;
  times["factor"] = solved.factor_seconds;
  times["solve"] = solved.solve_seconds;

  progress.begin("write");
  const auto write_start = Clock::now();
  br::ReliefMesh relief = br::lift(planar, heights);
  nlohmann::ordered_json bytes;
  if (!cmd.heightmap.empty()) {
    br::write_heightmap(cmd.heightmap, relief, image.width, image.height);
    bytes["heightmap"] = fs::file_size(cmd.heightmap);
  }
  if (!cmd.preview.empty()) {
    br::write_shaded_preview(cmd.preview, relief, image.width, image.height);
    bytes["preview"] = fs::file_size(cmd.preview);
  }
  br::OutputScale scale;
  scale.height = cmd.height.value_or(0.0);
  scale.width_mm = cmd.width_mm.value_or(0.0);
  const double xy_scale = br::apply_output_scale(relief, scale);
  const double z_min = relief.vertices.col(2).minCoeff(), z_max = relief.vertices.col(2).maxCoeff();
  const std::size_t relief_vertices = static_cast<std::size_t>(relief.vertices.rows());
  const std::size_t relief_facets = static_cast<std::size_t>(relief.triangles.rows());
  if (cmd.solid) {
    // Default base: a twentieth of the width, enough to hold a plaque together.
    const double width = relief.vertices.col(0).maxCoeff() - relief.vertices.col(0).minCoeff();
    relief = br::make_solid(relief, cmd.base.value_or(0.05 * width));
  }
  bytes["mesh"] = br::write_mesh(cmd.output, relief);
  times["write"] = std::chrono::duration<double>(Clock::now() - write_start).count();
  progress.end();
  times["total"] = std::chrono::duration<double>(Clock::now() - start).count();

  if (!cmd.report.empty()) {
    report["input"] = {{"path", cmd.input},
                       {"width", image.width},
                       {"height", image.height},
                       {"channels", loaded.channels},
                       {"bits", loaded.bits},
                       {"background_from", loaded.background_from},
                       {"foreground_pixels", loaded.foreground_pixels},
                       {"repaired_pixels", loaded.repaired_pixels},
                       {"normal_y", loaded.flipped_y ? "down" : "up"},
                       {"normal_y_decision", loaded.normal_y_decision}};
    report["mesh"] = {{"mode", "full"},
                      {"cutout", cmd.cutout},
                      {"diagonal", cmd.diagonal},
                      {"vertices", relief_vertices},
                      {"facets", relief_facets},
                      {"solid_vertices", cmd.solid ? static_cast<std::size_t>(relief.vertices.rows()) : 0},
                      {"solid_facets", cmd.solid ? static_cast<std::size_t>(relief.triangles.rows()) : 0}};
    report["params"] = {{"beta", params.beta},
                        {"delta", params.delta},
                        {"energy", cmd.energy},
                        {"max_slope", params.max_slope}};
    report["solve"] = {{"solver", solved.solver},
                       {"unknowns", solved.unknowns},
                       {"nonzeros", solved.nonzeros},
                       {"iterations", solved.iterations},
                       {"relative_residual", solved.relative_residual}};
    report["heights"] = {{"min", z_min},
                         {"max", z_max},
                         {"units", cmd.width_mm ? "mm" : "px"},
                         {"xy_scale", xy_scale}};
    report["bytes_written"] = bytes;
    report["seconds"] = times;
    br::write_text_file(cmd.report, report.dump(2) + "\n");
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // Page faults are the largest single cost of a million-pixel run on the VMs we measured
  // (a third of all cycles): glibc hands big blocks back to the kernel on free and faults
  // them in again on the next allocation. Keeping freed memory in the heap avoids that.
  mallopt(M_MMAP_THRESHOLD, 1 << 30);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  CLI::App app{"basrelief: bas-relief meshes from normal images"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "basrelief 0.1.0");

  ReliefCommand cmd;
  CLI::App* relief = app.add_subcommand("relief", "Build a relief mesh from a normal image");
  relief->add_option("INPUT", cmd.input, "Normal image: PNG (8/16-bit), TIFF or OpenEXR")->required();
  relief->add_option("-o,--output", cmd.output, "Output mesh: .stl (binary), .ply (binary) or .obj")
      ->required();
  relief->add_option("--normal-y", cmd.normal_y,
                     "Green channel: up (OpenGL), down (DirectX), auto (decided from the data)")
      ->check(CLI::IsMember({"up", "down", "auto"}))
      ->capture_default_str();
  relief->add_option("--mask", cmd.mask, "Mask image: nonzero = object (overrides alpha)");
  relief->add_flag("--full", cmd.full, "Reconstruct on the full pixel grid (the only mode for now)");
  relief->add_flag("--cutout", cmd.cutout, "Keep only the object and a one-pixel rim, not the plaque");
  relief->add_option("--diagonal", cmd.diagonal, "Pixel-quad split of the grid: rising (/) or falling (\\)")
      ->check(CLI::IsMember({"rising", "falling"}))
      ->capture_default_str();
  relief->add_option("--energy", cmd.energy, "Facet energy: paper (Eq. 5) or gradient (isotropic P1)")
      ->check(CLI::IsMember({"paper", "gradient"}))
      ->capture_default_str();
  relief->add_option("--beta", cmd.beta, "Style: pull toward delta (0 = pure integration), per px^2")
      ->capture_default_str();
  relief->add_option("--delta", cmd.delta, "Height the relief is pulled toward, in pixels")
      ->capture_default_str();
  relief->add_option("--max-slope", cmd.max_slope, "Largest target slope (silhouettes are clamped)")
      ->capture_default_str();
  relief->add_option("--solver", cmd.solver,
                     "auto, mg (multigrid CG), dct (DCT-preconditioned CG) or direct (LDL^T)")
      ->check(CLI::IsMember({"auto", "mg", "dct", "direct"}))
      ->capture_default_str();
  relief->add_option("--height", cmd.height, "Rescale so the highest point is H (mm with --width-mm)");
  relief->add_option("--width-mm", cmd.width_mm, "Scale the whole relief to this width in mm");
  relief->add_flag("--solid", cmd.solid, "Close the relief with walls and a flat bottom (printable)");
  relief->add_option("--base", cmd.base, "With --solid: thickness under the lowest point (default 5% of width)");
  relief->add_option("--heightmap", cmd.heightmap, "Also write a 16-bit greyscale PNG heightmap (CAM)");
  relief->add_option("--preview", cmd.preview, "Also write a shaded PNG picture of the relief");
  relief->add_option("--report", cmd.report, "Write figures and stage times as JSON");
  relief->add_option("--max-pixels", cmd.max_pixels, "Refuse larger images")->capture_default_str();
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
  } catch (const br::SolverError& e) {
    std::fprintf(stderr, "basrelief: solver failed: %s\n", e.what());
    return 3;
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
