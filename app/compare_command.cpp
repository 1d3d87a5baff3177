// `basrelief compare`: the paper's distance between two meshes (Eq. 8), or the appearance error
// of a relief against the normal image it was made from; numbers on stdout, JSON and pictures on
// request.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "basrelief/export.h"
#include "basrelief/heatmap.h"
#include "basrelief/io.h"
#include "basrelief/metrics.h"
#include "cli.h"
#include "output_files.h"

namespace basrelief::cli {

namespace br = basrelief;
namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

namespace {

struct CompareCommand {
  std::string mesh, reference, normals, mask, report, json, heatmap, colored;
  std::string background = "auto";
  std::string normal_y = "auto";
  bool symmetric = false, fit_height = false, oblique = false, quiet = false;
  double heatmap_max = 0;
  int size = 1024;
};

std::string fixed(double v, int digits = 6) {
  char text[64];
  std::snprintf(text, sizeof text, "%.*g", digits, v);
  return text;
}

std::string name_of(const std::string& path) { return fs::path(path).filename().string(); }

void validate_command(const CompareCommand& cmd) {
  const bool appearance = !cmd.normals.empty();
  if (appearance && !cmd.reference.empty())
    throw br::InvalidInputError(
        "give either a REFERENCE mesh (distance) or --normals (appearance error), not both");
  if (!appearance && cmd.reference.empty())
    throw br::InvalidInputError(
        "compare needs a REFERENCE mesh (distance) or --normals NORMALS (appearance error)");
  if (appearance && (cmd.symmetric || !cmd.colored.empty()))
    throw br::InvalidInputError("--symmetric and --colored compare two meshes, not --normals");
  if (!appearance && (!cmd.mask.empty() || !cmd.report.empty() || cmd.fit_height ||
                      cmd.normal_y != "auto" || cmd.background != "auto"))
    throw br::InvalidInputError(
        "--mask, --background, --report, --fit-height and --normal-y need --normals");
  if (!appearance && cmd.oblique && cmd.heatmap.empty())
    throw br::InvalidInputError("--oblique needs --heatmap");
  if (appearance && cmd.oblique)
    throw br::InvalidInputError("--oblique draws a mesh: the appearance heat map is the image");
  if (cmd.heatmap_max < 0 || !std::isfinite(cmd.heatmap_max))
    throw br::InvalidInputError("--heatmap-max must be > 0");
  if (cmd.size < 16 || cmd.size > 16384)
    throw br::InvalidInputError("--size must be 16 to 16384 pixels");
  if (!cmd.heatmap.empty() && lower_ext(cmd.heatmap) != ".png")
    throw br::InvalidInputError("--heatmap '" + cmd.heatmap + "' must end in .png");
  if (!cmd.colored.empty() && lower_ext(cmd.colored) != ".ply")
    throw br::InvalidInputError("--colored '" + cmd.colored + "' must end in .ply");
  for (const auto& [path, what] :
       {std::pair{&cmd.json, "--json"}, {&cmd.heatmap, "--heatmap"}, {&cmd.colored, "--colored"}})
    if (!path->empty()) require_writable(*path, what);
}

Json distance_json(const br::SurfaceDistance& d) {
  return {{"max", d.max},
          {"mean", d.mean},
          {"rms", d.rms},
          {"max_relative", d.max_relative},
          {"mean_relative", d.mean_relative},
          {"rms_relative", d.rms_relative},
          {"vertices", d.per_vertex.size()},
          {"reference_triangles", d.reference_triangles},
          {"reference_diagonal", d.diagonal}};
}

void print_distance(const std::string& from, const std::string& to, const br::SurfaceDistance& d) {
  std::printf(
      "from the %zu vertices of %s to the surface of %s (%zu triangles; bounding-box "
      "diagonal %s)\n",
      d.per_vertex.size(), from.c_str(), to.c_str(), d.reference_triangles,
      fixed(d.diagonal).c_str());
  std::printf("  %-5s %14s %14s\n", "", "absolute", "/ diagonal");
  std::printf("  %-5s %14s %14s\n", "max", fixed(d.max).c_str(), fixed(d.max_relative).c_str());
  std::printf("  %-5s %14s %14s\n", "mean", fixed(d.mean).c_str(), fixed(d.mean_relative).c_str());
  std::printf("  %-5s %14s %14s\n", "rms", fixed(d.rms).c_str(), fixed(d.rms_relative).c_str());
}

int run_distance(const CompareCommand& cmd, const Progress& progress, OutputFiles& files) {
  const br::ReliefMesh mesh = br::read_mesh(cmd.mesh);
  const br::ReliefMesh reference = br::read_mesh(cmd.reference);
  Json out;
  out["schema"] = "basrelief-compare";
  out["schema_version"] = 1;
  out["kind"] = "surface_distance";
  out["mesh"] = cmd.mesh;
  out["reference"] = cmd.reference;
  out["units"] =
      "the meshes' length units; *_relative: divided by the reference's bounding-box diagonal";
  br::SurfaceDistance forward;
  std::printf("surface distance (paper Eq. 8, vertex to surface)\n");
  if (cmd.symmetric) {
    br::SymmetricSurfaceDistance s = br::symmetric_surface_distance(mesh, reference);
    print_distance(name_of(cmd.mesh), name_of(cmd.reference), s.forward);
    print_distance(name_of(cmd.reference), name_of(cmd.mesh), s.backward);
    std::printf("two-sided Hausdorff distance: max %s (%s of %s's diagonal)\n",
                fixed(s.max).c_str(), fixed(s.max_relative).c_str(),
                name_of(cmd.reference).c_str());
    out["forward"] = distance_json(s.forward);
    out["backward"] = distance_json(s.backward);
    out["hausdorff"] = {{"max", s.max}, {"max_relative", s.max_relative}};
    forward = std::move(s.forward);
  } else {
    forward = br::surface_distance(mesh, reference);
    print_distance(name_of(cmd.mesh), name_of(cmd.reference), forward);
    out["forward"] = distance_json(forward);
  }
  if (!cmd.heatmap.empty()) {
    br::HeatmapOptions options;
    options.size = cmd.size;
    options.max_value = cmd.heatmap_max;
    options.title = "distance of " + name_of(cmd.mesh) + " to " + name_of(cmd.reference) +
                    ": max " + fixed(forward.max, 4) + " (" + fixed(100 * forward.max_relative, 3) +
                    "% of the diagonal)";
    if (cmd.oblique) {
      options.azimuth_deg = br::kObliqueAzimuthDeg;
      options.elevation_deg = br::kObliqueElevationDeg;
    }
    br::ColourScale scale;
    files.write(cmd.heatmap, [&](std::ostream& o) {
      scale = br::write_mesh_heatmap(o, mesh, forward.per_vertex, options);
    });
    out["heatmap"] = {{"path", cmd.heatmap}, {"scale_min", scale.lo}, {"scale_max", scale.hi}};
    progress.note("heat map: " + cmd.heatmap + " (colour bar 0 to " + fixed(scale.hi) + ")");
  }
  if (!cmd.colored.empty()) {
    const br::ColourScale scale = br::colour_scale(forward.per_vertex, cmd.heatmap_max);
    files.write(cmd.colored, [&](std::ostream& o) {
      br::write_colored_ply(o, mesh, br::heat_colours(forward.per_vertex, scale));
    });
    out["colored"] = {{"path", cmd.colored}, {"scale_min", scale.lo}, {"scale_max", scale.hi}};
  }
  if (!cmd.json.empty()) files.write(cmd.json, [&](std::ostream& o) { o << out.dump(2) << "\n"; });
  return 0;
}

// What a relief report says about the relief's frame and the image it was made from.
struct ReportFacts {
  br::ReliefFrame frame;
  int width = 0, height = 0;
  std::string normal_y;  // "up" or "down"
};

ReportFacts read_report(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw br::IOError("cannot read report '" + path + "'");
  ReportFacts facts;
  try {
    const nlohmann::json r = nlohmann::json::parse(in);
    if (r.value("schema", "") != "basrelief-report")
      throw br::InvalidInputError("'" + path + "' is not a basrelief relief report");
    facts.frame.xy_scale = r.at("heights").at("xy_scale").get<double>();
    facts.frame.z_scale = r.at("heights").at("z_scale").get<double>();
    if (r.at("heights").contains("offset")) {
      const std::vector<double> offset = r.at("heights").at("offset").get<std::vector<double>>();
      if (offset.size() != 3 ||
          !std::all_of(offset.begin(), offset.end(), [](double v) { return std::isfinite(v); }))
        throw br::InvalidInputError("report '" + path + "' has an offset that is not 3 numbers");
      facts.frame.offset = Eigen::Vector3d(offset[0], offset[1], offset[2]);
    }
    facts.width = r.at("input").at("width").get<int>();
    facts.height = r.at("input").at("height").get<int>();
    facts.normal_y = r.at("input").value("normal_y", "");
  } catch (const nlohmann::json::exception& e) {
    throw br::InvalidInputError("report '" + path + "' cannot be read: " + e.what());
  }
  if (!(facts.frame.xy_scale > 0) || !(facts.frame.z_scale > 0))
    throw br::InvalidInputError("report '" + path + "' has scales that are not > 0");
  return facts;
}

int run_appearance(const CompareCommand& cmd, const Progress& progress, OutputFiles& files) {
  std::optional<ReportFacts> report;
  if (!cmd.report.empty()) report = read_report(cmd.report);
  br::LoadOptions load;
  load.mask_path = cmd.mask;
  load.background = br::parse_background(cmd.background);
  load.normal_y = cmd.normal_y == "up"     ? br::NormalY::Up
                  : cmd.normal_y == "down" ? br::NormalY::Down
                                           : br::NormalY::Auto;
  // The relief was made with the y convention its report states; measure with the same.
  if (report && cmd.normal_y == "auto" && !report->normal_y.empty())
    load.normal_y = report->normal_y == "down" ? br::NormalY::Down : br::NormalY::Up;
  br::LoadReport loaded;
  const br::NormalImage image = br::load_normal_image(cmd.normals, load, &loaded);
  // Notes wait for the measurement, so that a failure is one line on stderr.
  std::vector<std::string> notes;
  notes.push_back("background: " + loaded.background_decision);
  for (const std::string& warning : loaded.warnings) notes.push_back("warning: " + warning);
  if (load.normal_y == br::NormalY::Auto) notes.push_back("normal y: " + loaded.normal_y_decision);
  if (report && (report->width != image.width || report->height != image.height))
    throw br::InvalidInputError("the report is of a " + std::to_string(report->width) + " x " +
                                std::to_string(report->height) + " image, the normals are " +
                                std::to_string(image.width) + " x " + std::to_string(image.height));
  const br::ReliefMesh written = br::read_mesh(cmd.mesh);
  br::ReliefFrame frame;
  std::string frame_from;
  if (report) {
    frame = report->frame;
    frame_from = "report";
  } else {
    frame = br::fit_relief_frame(written, image.foreground, image.width, image.height);
    frame_from = "fitted";
    notes.push_back("no --report: x, y fitted to the image (" + fixed(frame.xy_scale) +
                    " units a pixel); heights taken as scaled alike, which holds unless the relief "
                    "was made with --height (then give --report, or --fit-height)");
  }
  br::ReliefMesh top = br::relief_top_surface(written, frame);
  double height_scale = 1;
  if (cmd.fit_height) {
    height_scale = br::best_height_scale(top, image);
    top.vertices.col(2) *= height_scale;
    frame.z_scale /= height_scale;
  }
  const br::AppearanceError e = br::appearance_error(top, image);
  if (e.pixels == 0)
    throw br::InvalidInputError(
        "the relief covers none of the image's object pixels: is it a "
        "relief of this image?");
  for (const std::string& note : notes) progress.note(note);
  std::printf(
      "appearance error of %s against %s: angle between the relief's and the input's "
      "normals over %zu object pixels, in degrees\n",
      name_of(cmd.mesh).c_str(), name_of(cmd.normals).c_str(), e.pixels);
  std::printf("  mean %s  median %s  p95 %s  max %s  rms %s\n", fixed(e.mean, 4).c_str(),
              fixed(e.median, 4).c_str(), fixed(e.p95, 4).c_str(), fixed(e.max, 4).c_str(),
              fixed(e.rms, 4).c_str());
  std::printf(
      "  relief frame (%s): x, y %s and z %s output units a pixel%s\n", frame_from.c_str(),
      fixed(frame.xy_scale).c_str(), fixed(frame.z_scale).c_str(),
      cmd.fit_height ? (", heights rescaled by " + fixed(height_scale) + " to fit").c_str() : "");
  if (e.uncovered > 0)
    std::printf("  %zu object pixels not covered by the relief (not measured)\n", e.uncovered);

  Json out;
  out["schema"] = "basrelief-compare";
  out["schema_version"] = 1;
  out["kind"] = "appearance_error";
  out["relief"] = cmd.mesh;
  out["normals"] = cmd.normals;
  out["units"] = "degrees";
  out["pixels"] = e.pixels;
  out["uncovered"] = e.uncovered;
  out["mean"] = e.mean;
  out["median"] = e.median;
  out["p95"] = e.p95;
  out["max"] = e.max;
  out["rms"] = e.rms;
  out["frame"] = {{"from", frame_from}, {"xy_scale", frame.xy_scale}, {"z_scale", frame.z_scale}};
  if (cmd.fit_height) out["frame"]["height_scale_fitted"] = height_scale;
  if (!cmd.heatmap.empty()) {
    br::HeatmapOptions options;
    options.size = cmd.size;
    // The per-pixel field is in floats: the bar tops out at the maximum printed above.
    options.max_value = cmd.heatmap_max > 0 ? cmd.heatmap_max : e.max;
    options.units = "degrees";
    options.title = "appearance error of " + name_of(cmd.mesh) + ": mean " + fixed(e.mean, 4) +
                    ", max " + fixed(e.max, 4) + " degrees";
    br::ColourScale scale;
    files.write(cmd.heatmap, [&](std::ostream& o) {
      scale = br::write_pixel_heatmap(o, image.width, image.height, e.degrees, options);
    });
    out["heatmap"] = {{"path", cmd.heatmap}, {"scale_min", scale.lo}, {"scale_max", scale.hi}};
  }
  if (!cmd.json.empty()) files.write(cmd.json, [&](std::ostream& o) { o << out.dump(2) << "\n"; });
  return 0;
}

int run_compare(const CompareCommand& cmd) {
  validate_command(cmd);
  // The outputs are one transaction: all written, or none (see output_files.h).
  OutputFiles files({cmd.mesh, cmd.reference, cmd.normals, cmd.mask, cmd.report});
  if (!cmd.json.empty()) files.declare(cmd.json, "JSON");
  if (!cmd.heatmap.empty()) files.declare(cmd.heatmap, "heat map");
  if (!cmd.colored.empty()) files.declare(cmd.colored, "coloured mesh");
  files.remove_stale();
  const Progress progress(cmd.quiet);
  const int code = cmd.normals.empty() ? run_distance(cmd, progress, files)
                                       : run_appearance(cmd, progress, files);
  files.commit();
  return code;
}

}  // namespace

Command add_compare_command(CLI::App& app) {
  auto cmd_ptr = std::make_shared<CompareCommand>();
  CompareCommand& cmd = *cmd_ptr;
  CLI::App* compare = app.add_subcommand(
      "compare",
      "Distance of a mesh to a reference mesh (paper Eq. 8), or a relief's appearance error "
      "against its normal image");
  compare->add_option("MESH", cmd.mesh, "Mesh to measure (a relief): STL, PLY, OBJ, OFF, glTF")
      ->required();
  compare->add_option("REFERENCE", cmd.reference,
                      "Reference mesh: distances from MESH's vertices to its surface");
  compare->add_flag("--symmetric", cmd.symmetric,
                    "Also from REFERENCE's vertices to MESH: the two-sided Hausdorff distance");
  compare->add_option("--normals", cmd.normals,
                      "Normal image MESH was made from: measure the appearance error instead");
  compare->add_option("--mask", cmd.mask, "With --normals: mask image (nonzero = object)");
  add_background_option(compare, cmd.background);
  compare
      ->add_option("--normal-y", cmd.normal_y,
                   "With --normals: green channel up, down or auto (default: the report's, else "
                   "decided from the data)")
      ->check(CLI::IsMember({"up", "down", "auto"}));
  compare->add_option("--report", cmd.report,
                      "With --normals: the relief's --report JSON, for its exact scales (else "
                      "fitted from the mesh)");
  compare->add_flag("--fit-height", cmd.fit_height,
                    "With --normals: rescale heights to best match the normals' slopes (a relief "
                    "made with --height, without its report)");
  compare->add_option("--json", cmd.json, "Also write the figures as JSON");
  compare->add_option("--heatmap", cmd.heatmap,
                      "Also draw the error as a PNG with its colour scale (distance: on MESH; "
                      "appearance: per pixel)");
  compare->add_option("--heatmap-max", cmd.heatmap_max,
                      "Top of the colour scale (default: the largest error), to compare pictures");
  compare->add_option("--colored", cmd.colored,
                      "Also write MESH as a PLY with the distance as vertex colours (MeshLab)");
  compare->add_flag("--oblique", cmd.oblique, "Distance heat map from below-left at 50 degrees");
  compare->add_option("--size", cmd.size, "Heat map: pixels of the picture's longest side")
      ->capture_default_str();
  compare->add_flag("-q,--quiet", cmd.quiet, "No notes on stderr");
  return {compare, [cmd_ptr] { return run_compare(*cmd_ptr); }};
}

}  // namespace basrelief::cli
