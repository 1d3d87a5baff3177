// The runs of the paper report: each section renders its inputs, calls make_relief, measures the
// results with the library's metrics and writers, and records every figure in the document.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <optional>
#include <ostream>
#include <streambuf>
#include <tuple>
#include <utility>

#include "basrelief/export.h"
#include "basrelief/heatmap.h"
#include "basrelief/io.h"
#include "basrelief/metrics.h"
#include "basrelief/pipeline.h"
#include "basrelief/render.h"
#include "basrelief/report.h"
#include "paper.h"

namespace paper {
namespace br = basrelief;
namespace fs = std::filesystem;
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n == 0 ? 0.0 : n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

void note(const std::string& text) {
  std::fprintf(stderr, "paper: %s\n", text.c_str());
  std::fflush(stderr);
}

// The shared models the report measures, in its order: the seven the issue names, then the
// public-domain Nefertiti. The first present one is the main model (figures of one model).
struct ModelFile {
  std::string name, file;
};
const std::vector<ModelFile> kDefaultModels = {{"armadillo", "armadillo.obj"},
                                               {"dragon", "dragon.obj"},
                                               {"happy-buddha", "happy-buddha.obj"},
                                               {"lucy", "lucy.obj"},
                                               {"bunny", "stanford-bunny.obj"},
                                               {"lion", "lion.off"},
                                               {"feline", "feline.obj"},
                                               {"nefertiti", "nefertiti-lowres.obj"}};

// An input of the report: a name and a normal image at any size.
struct Source {
  std::string name, file;
  std::size_t model_triangles = 0;
  std::function<br::NormalImage(int size)> image;
};

// The view every model is rendered from: the library's default (front, +y up, 5% margin).
br::RenderOptions view_of_size(int size) {
  br::RenderOptions view;
  view.size = size;
  return view;
}

// Counts what is written to it and keeps nothing: file sizes without the disk.
class CountingBuffer : public std::streambuf {
 protected:
  int_type overflow(int_type c) override { return traits_type::not_eof(c); }
  std::streamsize xsputn(const char*, std::streamsize n) override { return n; }
};

Json mesh_sizes(const br::ReliefMesh& mesh) {
  CountingBuffer buffer;
  std::ostream out(&buffer);
  Json j;
  for (const auto& [key, format] :
       {std::pair{"stl", br::MeshFormat::Stl}, std::pair{"ply", br::MeshFormat::Ply}}) {
    const auto start = Clock::now();
    const std::size_t bytes = br::write_mesh(out, mesh, format);
    j[std::string(key) + "_bytes"] = bytes;
    j[std::string(key) + "_write_seconds"] = seconds_since(start);
  }
  return j;
}

const char* energy_name(br::Energy e) { return e == br::Energy::Paper ? "paper" : "gradient"; }

// One call of make_relief and its wall time. The full-resolution reference that
// compare_with_full adds is a measurement, not part of making the relief: its stage is taken
// out of `seconds`.
struct Run {
  br::ReliefOptions options;
  br::ReliefResult result;
  double seconds = 0;
  [[nodiscard]] const br::ReliefLevel& level() const { return result.levels.front(); }
};

Run run(const br::NormalImage& image, const br::ReliefOptions& options) {
  Run r;
  r.options = options;
  const auto start = Clock::now();
  r.result = br::make_relief(image, options);
  r.seconds = seconds_since(start);
  for (const auto& [stage, seconds] : r.result.seconds)
    if (stage == "full_reference") r.seconds -= seconds;
  return r;
}

br::ReliefOptions adaptive_options(const std::string& k, br::Energy energy) {
  br::ReliefOptions o;
  o.levels = {br::parse_density_level(k)};
  o.params.energy = energy;
  return o;
}

br::ReliefOptions full_options(br::Energy energy) {
  br::ReliefOptions o;
  o.mesh = br::MeshMode::Full;
  o.params.energy = energy;
  return o;
}

br::ReliefOptions error_options(std::size_t triangles, br::Energy energy) {
  br::ReliefOptions o;
  o.mesh = br::MeshMode::Error;
  o.triangles = triangles;
  o.params.energy = energy;
  return o;
}

Json height_error_json(const br::HeightError& e) {
  return {{"rms", e.rms},
          {"max", e.max},
          {"p99", e.p99},
          {"rms_near_outline", e.rms_near_outline},
          {"rms_interior", e.rms_interior},
          {"reference_range_px", e.reference_range},
          {"pixels", e.pixels}};
}

Json distance_json(const br::SurfaceDistance& d) {
  return {{"max", d.max},
          {"mean", d.mean},
          {"rms", d.rms},
          {"diagonal", d.diagonal},
          {"max_relative", d.max_relative},
          {"mean_relative", d.mean_relative},
          {"rms_relative", d.rms_relative},
          {"vertices", d.per_vertex.size()},
          {"reference_triangles", d.reference_triangles}};
}

// Eq. 8 from the level's vertices to the full relief's surface ("dh"), and the other way
// ("dh_reverse", from the full relief's vertices to the level's surface, divided by the same
// full-relief diagonal). The reverse direction matters for the error-driven mesh: its vertices
// are pixel centres at the full relief's own heights, so Eq. 8 alone is zero for it whatever
// its error between the vertices. Returns the per-vertex distances of both (the level's
// vertices, the full relief's vertices).
// The reverse direction costs most of the report's time (1M queries of a 1024 px plaque against
// a mesh whose large background triangles overlap in the tree), so it is only measured when
// `reverse` is set.
std::pair<std::vector<double>, std::vector<double>> distances(
    const br::ReliefMesh& level, const br::SurfaceDistanceReference& full_surface,
    const br::ReliefMesh& full, Json& row, bool reverse = true) {
  const auto start = Clock::now();
  br::SurfaceDistance forward = full_surface.distance_from(level);
  row["dh"] = distance_json(forward);
  if (!reverse) {
    row["distance_seconds"] = seconds_since(start);
    return {std::move(forward.per_vertex), {}};
  }
  br::SurfaceDistance backward = br::surface_distance(full, level);
  Json back = distance_json(backward);
  const double diagonal = forward.diagonal;
  back["diagonal"] = diagonal;
  back["max_relative"] = diagonal > 0 ? backward.max / diagonal : 0.0;
  back["mean_relative"] = diagonal > 0 ? backward.mean / diagonal : 0.0;
  back["rms_relative"] = diagonal > 0 ? backward.rms / diagonal : 0.0;
  row["dh_reverse"] = back;
  row["distance_seconds"] = seconds_since(start);
  return {std::move(forward.per_vertex), std::move(backward.per_vertex)};
}

// Everything a level's tables need, from one run; the library's own report of it is kept in
// runs/ (`report_file`, relative to the output folder).
Json level_json(const Run& r, const std::string& label, const Settings& s,
                const std::string& report_file) {
  const br::ReliefLevel& level = r.level();
  Json j;
  j["label"] = label;
  j["mode"] = br::mesh_mode_name(r.options.mesh);
  if (r.options.mesh == br::MeshMode::Adaptive) j["k"] = level.k;
  j["energy"] = energy_name(r.options.params.energy);
  j["beta"] = r.options.params.beta;
  j["delta"] = r.options.params.delta;
  j["facet_target"] =
      r.options.params.facet_target == br::FacetTarget::Pixels ? "pixels" : "vertices";
  j["cutout"] = r.options.cutout;
  if (r.options.triangles) j["triangle_budget"] = r.options.triangles;
  j["vertices"] = level.stats.vertices;
  j["facets"] = level.stats.facets;
  j["object_facets"] = level.stats.object_facets;
  j["full_facets"] = level.stats.full_facets;
  j["full_object_facets"] = level.stats.full_object_facets;
  j["facet_ratio"] = level.stats.facet_ratio;
  j["object_facet_ratio"] = level.stats.object_facet_ratio;
  Json stages = Json::object();
  for (const auto* times : {&r.result.seconds, &level.seconds})
    for (const auto& [stage, seconds] : *times) stages[stage] = seconds;
  j["stage_seconds"] = stages;
  j["seconds"] = r.seconds;
  j["solver"] = level.solve.solver;
  j["iterations"] = level.solve.iterations;
  j["height_min_px"] = level.heights.size() ? level.heights.minCoeff() : 0.0;
  j["height_max_px"] = level.heights.size() ? level.heights.maxCoeff() : 0.0;
  if (level.error_vs_full) j["error_vs_full"] = height_error_json(*level.error_vs_full);
  if (level.appearance)
    j["appearance_degrees"] = {
        {"mean", level.appearance->mean}, {"median", level.appearance->median},
        {"p95", level.appearance->p95},   {"max", level.appearance->max},
        {"rms", level.appearance->rms},   {"pixels", level.appearance->pixels}};
  j["warnings"] = level.warnings;
  j["sizes"] = mesh_sizes(level.relief);
  br::write_text_file((fs::path(s.out) / report_file).string(),
                      br::relief_report_json(r.result, 0, r.options));
  j["report"] = report_file;
  return j;
}

// The full-resolution relief's heights as height_error takes its reference: one per pixel,
// row-major from the top, read off the plaque's vertices at the pixel centres (x = col + 0.5,
// y = height - row - 0.5, types.h). The same reference compare_with_full solves for again.
std::vector<double> pixel_heights(const br::ReliefMesh& full, int width, int height) {
  std::vector<double> z(static_cast<std::size_t>(width) * static_cast<std::size_t>(height), 0.0);
  for (Eigen::Index v = 0; v < full.vertices.rows(); ++v) {
    const auto col = static_cast<long>(std::floor(full.vertices(v, 0)));
    const auto row = static_cast<long>(std::floor(height - full.vertices(v, 1)));
    if (col >= 0 && row >= 0 && col < width && row < height)
      z[static_cast<std::size_t>(row * width + col)] = full.vertices(v, 2);
  }
  return z;
}

// A file name from a label: "k=5/9" -> "k5_9".
std::string slug(std::string text) {
  std::string out;
  for (char c : text) {
    if (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.')
      out += c;
    else if (c == '/' || c == ' ')
      out += '_';
  }
  return out;
}

struct Context {
  const Settings& settings;
  Json& doc;
  std::string path(const std::string& relative) const {
    return (fs::path(settings.out) / relative).string();
  }
  void skip(const std::string& section, const std::string& name, const std::string& why) {
    doc["skipped"].push_back({{"section", section}, {"model", name}, {"reason", why}});
    note("skipped " + name + " (" + section + "): " + why);
  }
  void fail(const std::string& section, const std::string& name, const std::string& why) {
    doc["failures"].push_back({{"section", section}, {"model", name}, {"error", why}});
    note("FAILED " + name + " (" + section + "): " + why);
  }
};

Json input_json(const Source& source, const br::NormalImage& image, double render_seconds) {
  const auto object =
      static_cast<std::size_t>(std::count(image.foreground.begin(), image.foreground.end(), 1));
  return {{"name", source.name},
          {"file", source.file},
          {"model_triangles", source.model_triangles ? Json(source.model_triangles) : Json()},
          {"width", image.width},
          {"height", image.height},
          {"object_pixels", object},
          {"render_seconds", render_seconds}};
}

// --- Fig. 6, Fig. 1, Fig. 7 and the size claim --------------------------------------------------

const std::vector<std::string> kLevels = {"1/2", "5/9", "5/7"};

// Kept for the main model's heat maps (Fig. 7), one energy's: per level, Eq. 8 on the level's
// vertices ("forward"), and the reverse distance drawn on the full relief for the adaptive level
// ("reverse") and for the error-driven mesh ("error reverse"; its Eq. 8 is zero).
struct HeatmapSet {
  std::string energy;
  br::ReliefMesh full;
  struct Map {
    std::string label, kind;
    br::ReliefMesh mesh;  // empty: the full relief
    std::vector<double> values;
  };
  std::vector<Map> maps;
};

void write_heatmaps(Context& c, const HeatmapSet& set, const std::string& prefix, Json& out) {
  // One scale for the Eq. 8 maps, one for the reverse maps (adaptive and error-driven side by
  // side): the reverse distances are several times larger and would leave Eq. 8's maps dark.
  double top_forward = 0, top_reverse = 0;
  for (const auto& m : set.maps)
    for (double v : m.values)
      (m.kind == "forward" ? top_forward : top_reverse) =
          std::max(m.kind == "forward" ? top_forward : top_reverse, v);
  out["scale_max_forward"] = top_forward;
  out["scale_max_reverse"] = top_reverse;
  br::write_mesh_preview(c.path(prefix + "-full.png"), set.full,
                         br::relief_preview_view(false, c.settings.picture_size));
  out["full_preview"] = prefix + "-full.png";
  out["pictures"] = Json::array();
  for (const auto& m : set.maps) {
    br::HeatmapOptions o;
    o.size = c.settings.picture_size;
    o.max_value = m.kind == "forward" ? top_forward : top_reverse;
    o.units = "px";
    o.title = m.label + " (" + set.energy + "): " +
              (m.kind == "forward" ? "Eq. 8, its vertices to the full relief"
                                   : "full relief's vertices to it");
    const std::string file = prefix + "-" + slug(m.kind) + "-" + slug(m.label) + ".png";
    br::write_mesh_heatmap(c.path(file), m.mesh.vertices.rows() ? m.mesh : set.full, m.values, o);
    out["pictures"].push_back({{"label", m.label}, {"kind", m.kind}, {"file", file}});
  }
}

void levels_of_model(Context& c, const Source& source, bool main_model, Json& model) {
  const Settings& s = c.settings;
  const auto render_start = Clock::now();
  const br::NormalImage image = source.image(s.size);
  model["input"] = input_json(source, image, seconds_since(render_start));
  const std::string stem = slug(source.name);
  if (main_model) {
    br::save_normal_image(c.path("pictures/" + stem + "-normals.png"), image, 8);
    model["input"]["picture"] = "pictures/" + stem + "-normals.png";
  }
  for (const br::Energy energy : {br::Energy::Gradient, br::Energy::Paper}) {
    const std::string e = energy_name(energy);
    note(source.name + ": " + e + " energy, full resolution");
    Json rows = Json::array();
    const std::string runs = "runs/" + stem + "-" + e + "-";
    const Run full = run(image, full_options(energy));
    Json full_row = level_json(full, "full", s, runs + "full.json");
    const bool timed = main_model && energy == br::Energy::Gradient && s.repeats > 1;
    // The same run again: the median of the times and of each stage's time (the other figures
    // are the same every time: the runs are deterministic).
    auto repeat_times = [&](const br::ReliefOptions& options, Json& row) {
      std::vector<double> times = {row["seconds"].get<double>()};
      std::vector<Json> stages = {row["stage_seconds"]};
      for (int i = 1; i < s.repeats; ++i) {
        const Run again = run(image, options);
        times.push_back(again.seconds);
        Json j = Json::object();
        for (const auto* list : {&again.result.seconds, &again.level().seconds})
          for (const auto& [stage, seconds] : *list) j[stage] = seconds;
        stages.push_back(j);
      }
      row["seconds_runs"] = times;
      row["seconds"] = median(times);
      row["stage_seconds_runs"] = stages;
      Json medians = Json::object();
      for (const auto& [stage, first] : stages.front().items()) {
        std::vector<double> v;
        for (const Json& j : stages)
          if (j.contains(stage)) v.push_back(j[stage].get<double>());
        medians[stage] = median(v);
      }
      row["stage_seconds"] = medians;
    };
    if (timed) repeat_times(full.options, full_row);
    rows.push_back(full_row);
    const auto surface_start = Clock::now();
    const br::SurfaceDistanceReference full_surface(full.level().relief);
    model["energies"][e]["reference_tree_seconds"] = seconds_since(surface_start);
    // Heat maps for the main model and for the public-domain Nefertiti (the README's figure).
    const bool heatmaps =
        main_model || (source.name == "nefertiti" && energy == br::Energy::Gradient);
    HeatmapSet maps{e, full.level().relief, {}};
    // The error against full resolution: height_error with the full run's heights, which is
    // what compare_with_full computes after solving the same grid once more (checked below).
    const std::vector<double> reference =
        pixel_heights(full.level().relief, image.width, image.height);
    // What is measured where, to keep `make paper` within minutes on two cores: everything on
    // the heat maps' models; elsewhere the error-driven meshes of the gradient energy only, and
    // the reverse distance (the expensive one) for those at k = 5/9.
    const bool everything = heatmaps;
    const bool error_runs = everything || energy == br::Energy::Gradient;
    model["energies"][e]["error_mode_measured"] = error_runs;
    for (const std::string& k : kLevels) {
      note(source.name + ": " + e + " energy, k = " + k + " and the error-driven mesh");
      const br::ReliefOptions options = adaptive_options(k, energy);
      const Run adaptive = run(image, options);
      Json row = level_json(adaptive, "k=" + k, s, runs + "k" + slug(k) + ".json");
      row["error_vs_full"] = height_error_json(br::height_error(
          adaptive.level().relief, reference, image.foreground, image.width, image.height));
      if (main_model && energy == br::Energy::Gradient && k == "5/9") {
        br::ReliefOptions compared = options;
        compared.compare_with_full = true;
        row["error_vs_full_by_compare_with_full"] =
            height_error_json(*run(image, compared).level().error_vs_full);
      }
      if (timed) repeat_times(options, row);
      auto [d, d_reverse] =
          distances(adaptive.level().relief, full_surface, full.level().relief, row, everything);
      if (main_model && energy == br::Energy::Gradient && k == "5/9") {
        const std::string file = "pictures/" + stem + "-triangulation-k" + slug(k) + ".png";
        br::write_triangulation_picture(c.path(file), image, adaptive.level().planar);
        row["triangulation_picture"] = file;
      }
      if (!error_runs) {
        rows.push_back(row);
        continue;
      }
      // The error-driven mesh at the same facet count (plaque and all).
      const Run error = run(image, error_options(adaptive.level().stats.facets, energy));
      Json error_row =
          level_json(error, "error at k=" + k, s, runs + "error-k" + slug(k) + ".json");
      auto [de, de_reverse] = distances(error.level().relief, full_surface, full.level().relief,
                                        error_row, everything || k == "5/9");
      row["error_mode"] = error_row;
      if (heatmaps) {
        maps.maps.push_back({"k=" + k, "forward", adaptive.level().relief, std::move(d)});
        maps.maps.push_back({"k=" + k, "reverse", {}, std::move(d_reverse)});
        maps.maps.push_back({"error at k=" + k, "error reverse", {}, std::move(de_reverse)});
      }
      rows.push_back(row);
    }
    model["energies"][e]["levels"] = rows;
    if (timed) model["energies"][e]["timing_runs"] = s.repeats;
    if (heatmaps) {
      Json heatmaps;
      write_heatmaps(c, maps, "pictures/" + stem + "-dh-" + e, heatmaps);
      model["energies"][e]["heatmaps"] = heatmaps;
    }
  }
  if (main_model) {
    // The size claim: the paper's full relief is object only (686k facets), so the cut-out is
    // measured beside the default plaque.
    note(source.name + ": cut-out at full resolution and k = 5/9 (size claim)");
    Json cutout = Json::array();
    br::ReliefOptions full_cut = full_options(br::Energy::Gradient);
    full_cut.cutout = true;
    cutout.push_back(
        level_json(run(image, full_cut), "full, cut-out", s, "runs/" + stem + "-cutout-full.json"));
    br::ReliefOptions k_cut = adaptive_options("5/9", br::Energy::Gradient);
    k_cut.cutout = true;
    cutout.push_back(
        level_json(run(image, k_cut), "k=5/9, cut-out", s, "runs/" + stem + "-cutout-k5_9.json"));
    model["cutout"] = cutout;
  }
}

// --- Fig. 8 and Fig. 9
// -----------------------------------------------------------------------------

Json style_row(Context& c, const br::NormalImage& image, const std::string& stem, double beta,
               double delta, const std::string& figure) {
  br::ReliefOptions o;  // the defaults: adaptive at k = 5/9, gradient energy, plaque
  o.params.beta = beta;
  o.params.delta = delta;
  o.measure_appearance = true;
  const Run r = run(image, o);
  char name[96];
  std::snprintf(name, sizeof name, "%s-%s-beta%g-delta%g", stem.c_str(), figure.c_str(), beta,
                delta);
  Json row =
      level_json(r, std::string("beta=") + std::to_string(beta) + " delta=" + std::to_string(delta),
                 c.settings, std::string("runs/") + name + ".json");
  row["relief_height_px"] = r.level().z_max - r.level().z_min;
  for (const bool oblique : {false, true}) {
    const std::string file =
        std::string("pictures/") + name + (oblique ? "-oblique" : "-front") + ".png";
    br::write_mesh_preview(c.path(file), r.level().relief,
                           br::relief_preview_view(oblique, c.settings.picture_size));
    row[oblique ? "preview_oblique" : "preview_front"] = file;
  }
  return row;
}

void style(Context& c, const Source& source) {
  const br::NormalImage image = source.image(c.settings.size);
  const std::string stem = slug(source.name);
  Json fig8 = {{"model", source.name}, {"rows", Json::array()}};
  for (const double delta : {1.0, 6.0, 11.0, 16.0}) {
    note(source.name + ": Fig. 8, delta = " + std::to_string(delta));
    fig8["rows"].push_back(style_row(c, image, stem, 0.1, delta, "fig8"));
  }
  Json fig9 = {{"model", source.name}, {"rows", Json::array()}};
  for (const double beta : {0.01, 0.1, 0.5, 1.0}) {
    note(source.name + ": Fig. 9, beta = " + std::to_string(beta));
    fig9["rows"].push_back(style_row(c, image, stem, beta, 15.0, "fig9"));
  }
  c.doc["fig8"] = fig8;
  c.doc["fig9"] = fig9;
}

// --- Fig. 3
// ----------------------------------------------------------------------------------------

// The planar triangulations, drawn on a small render so that the triangles can be seen (the
// picture writer enlarges up to 4 times).
void triangulation(Context& c, const Source& source, int size) {
  const br::NormalImage image = source.image(size);
  const std::string stem = slug(source.name);
  Json fig3 = {{"model", source.name}, {"size", size}, {"rows", Json::array()}};
  fig3["input"] = input_json(source, image, 0);
  for (const std::string k : {"1/2", "5/9", "5/8", "5/7"}) {
    note(source.name + ": Fig. 3, k = " + k + " at " + std::to_string(size) + " px");
    const Run r = run(image, adaptive_options(k, br::Energy::Gradient));
    const std::string file = "pictures/" + stem + "-fig3-k" + slug(k) + ".png";
    br::write_triangulation_picture(c.path(file), image, r.level().planar);
    fig3["rows"].push_back({{"k", k},
                            {"facets", r.level().stats.facets},
                            {"object_facets", r.level().stats.object_facets},
                            {"vertices", r.level().stats.vertices},
                            {"object_facet_ratio", r.level().stats.object_facet_ratio},
                            {"picture", file}});
  }
  c.doc["fig3"] = fig3;
}

// --- Small images with much outline
// ---------------------------------------------------------------

void outline_of_model(Context& c, const Source& source, bool main_model, Json& rows) {
  const Settings& s = c.settings;
  const br::NormalImage image = source.image(s.outline_size);
  const std::string stem = slug(source.name) + "-outline";
  note(source.name + ": " + std::to_string(s.outline_size) + " px, full, adaptive and error");
  const Run full = run(image, full_options(br::Energy::Gradient));
  const br::SurfaceDistanceReference full_surface(full.level().relief);
  const auto budget = static_cast<std::size_t>(
      std::lround(s.outline_fraction * static_cast<double>(full.level().stats.facets)));
  br::ReliefOptions options;  // adaptive at k = 5/9 with the budget, gradient energy, plaque
  options.triangles = budget;
  options.compare_with_full = true;
  const Run adaptive = run(image, options);
  // The same with the paper's facet target (the vertex normals' average), for comparison.
  br::ReliefOptions vertices = options;
  vertices.params.facet_target = br::FacetTarget::Vertices;
  const Run adaptive_vertices = run(image, vertices);
  const Run error = run(image, error_options(adaptive.level().stats.facets, br::Energy::Gradient));
  Json row;
  row["input"] = input_json(source, image, 0);
  row["budget"] = budget;
  row["full"] = level_json(full, "full", s, "runs/" + stem + "-full.json");
  row["adaptive"] = level_json(adaptive, "adaptive", s, "runs/" + stem + "-adaptive.json");
  row["adaptive_vertex_target"] = level_json(adaptive_vertices, "adaptive, vertex target", s,
                                             "runs/" + stem + "-adaptive-vertex-target.json");
  row["error_mode"] = level_json(error, "error", s, "runs/" + stem + "-error.json");
  auto [da, da_reverse] =
      distances(adaptive.level().relief, full_surface, full.level().relief, row["adaptive"]);
  auto [de, de_reverse] =
      distances(error.level().relief, full_surface, full.level().relief, row["error_mode"]);
  distances(adaptive_vertices.level().relief, full_surface, full.level().relief,
            row["adaptive_vertex_target"]);
  if (main_model) {
    // Where the two meshes leave the full relief: the full relief's vertices coloured by their
    // distance to each (the error-driven mesh's own vertices are on it), one scale.
    double top = 0;
    for (const double v : da_reverse) top = std::max(top, v);
    for (const double v : de_reverse) top = std::max(top, v);
    for (const auto& [label, r, d] : {std::tuple{"adaptive", &adaptive, &da_reverse},
                                      std::tuple{"error", &error, &de_reverse}}) {
      br::HeatmapOptions o;
      o.size = s.picture_size;
      o.max_value = top;
      o.units = "px";
      o.title = std::string(label) + " at " + std::to_string(r->level().stats.facets) +
                " facets: full relief's vertices to it";
      const std::string file = "pictures/" + stem + "-reverse-" + label + ".png";
      br::write_mesh_heatmap(c.path(file), full.level().relief, *d, o);
      row[label == std::string("adaptive") ? "adaptive" : "error_mode"]["heatmap"] = file;
    }
  }
  rows.push_back(row);
}

std::vector<Source> sources(Context& c) {
  const Settings& s = c.settings;
  std::vector<Source> out;
  if (s.smoke) {
    Source medallion;
    medallion.name = "medallion (synthetic)";
    medallion.file = "render_analytic_normals(medallion_scene())";
    medallion.image = [](int size) {
      return br::render_analytic_normals(br::medallion_scene(), size, size);
    };
    out.push_back(std::move(medallion));
    return out;
  }
  std::vector<ModelFile> files;
  if (s.models.empty()) {
    files = kDefaultModels;
  } else {
    for (const std::string& f : s.models) {
      // The default list's name for its files ("stanford-bunny.obj" is the bunny).
      const auto known = std::find_if(kDefaultModels.begin(), kDefaultModels.end(),
                                      [&](const ModelFile& m) { return m.file == f; });
      files.push_back(
          {known != kDefaultModels.end() ? known->name : fs::path(f).stem().string(), f});
    }
  }
  for (const ModelFile& f : files) {
    const fs::path path = fs::path(s.data) / "models" / f.file;
    std::error_code ec;
    if (!fs::is_regular_file(path, ec)) {
      c.skip("all", f.name, "absent: " + path.string());
      continue;
    }
    try {
      auto mesh = std::make_shared<br::ReliefMesh>(br::read_mesh(path.string()));
      Source source;
      source.name = f.name;
      source.file = "models/" + f.file;
      source.model_triangles = static_cast<std::size_t>(mesh->triangles.rows());
      source.image = [mesh](int size) { return br::render_model(*mesh, view_of_size(size)).image; };
      out.push_back(std::move(source));
    } catch (const br::Error& e) {
      c.skip("all", f.name, std::string("cannot be read: ") + e.what());
    }
  }
  return out;
}

// Runs `work` for one model of a section; a failure is recorded and the report goes on.
void guarded(Context& c, const std::string& section, const std::string& name,
             const std::function<void()>& work) {
  try {
    work();
  } catch (const std::exception& e) {
    c.fail(section, name, e.what());
  }
}

}  // namespace

bool wants(const Settings& s, const std::string& section) {
  return s.only.empty() || s.only.count(section) > 0;
}

Json measure(const Settings& s) {
  Json doc;
  doc["skipped"] = Json::array();
  doc["failures"] = Json::array();
  Context c{s, doc};
  fs::create_directories(fs::path(s.out) / "pictures");
  fs::create_directories(fs::path(s.out) / "runs");
  const std::vector<Source> inputs = sources(c);
  doc["models_measured"] = Json::array();
  for (const Source& source : inputs) doc["models_measured"].push_back(source.name);
  // The methods section reads its own models (Table 1 and 2's), so it runs before the others.
  if (wants(s, "methods")) {
    const auto start = Clock::now();
    doc["methods"] = measure_methods(s, doc["skipped"], doc["failures"]);
    doc["section_seconds"]["methods"] = seconds_since(start);
  }
  if (inputs.empty()) return doc;
  const Source& main_source = inputs.front();
  // Fig. 3's small render: a quarter of the main size (the paper's pictures are small too).
  const int fig3_size = std::max(32, s.size / 4);

  if (wants(s, "levels")) {
    const auto start = Clock::now();
    doc["levels"] = Json::array();
    for (std::size_t i = 0; i < inputs.size(); ++i) {
      guarded(c, "levels", inputs[i].name, [&] {
        Json model;
        levels_of_model(c, inputs[i], i == 0, model);
        doc["levels"].push_back(model);
      });
    }
    doc["section_seconds"]["levels"] = seconds_since(start);
  }
  if (wants(s, "style")) {
    const auto start = Clock::now();
    guarded(c, "style", main_source.name, [&] { style(c, main_source); });
    doc["section_seconds"]["style"] = seconds_since(start);
  }
  if (wants(s, "triangulation")) {
    const auto start = Clock::now();
    guarded(c, "triangulation", main_source.name,
            [&] { triangulation(c, main_source, fig3_size); });
    doc["section_seconds"]["triangulation"] = seconds_since(start);
  }
  if (wants(s, "outline")) {
    const auto start = Clock::now();
    Json rows = Json::array();
    for (std::size_t i = 0; i < inputs.size(); ++i)
      guarded(c, "outline", inputs[i].name, [&] { outline_of_model(c, inputs[i], i == 0, rows); });
    doc["outline"] = {{"size", s.outline_size}, {"fraction", s.outline_fraction}, {"rows", rows}};
    doc["section_seconds"]["outline"] = seconds_since(start);
  }
  return doc;
}

}  // namespace paper
