// The methods section of the paper report: Table 1 (time of each method), Table 2 (D_H of each
// against the paper's method, Eq. 8 normalised by its relief's diagonal) and Fig. 11 (reliefs of
// three models side by side, with each one's appearance error), on the shared models rendered to
// normal and depth images from one view. Every method is one row of methods().
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <utility>

#include "basrelief/export.h"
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

void note(const std::string& text) {
  std::fprintf(stderr, "paper: %s\n", text.c_str());
  std::fflush(stderr);
}

// What a method gets: the model and its view (for methods that work on the model itself), its
// normal and depth images from that view, and the height every relief is scaled to.
struct MethodCase {
  const br::ReliefMesh& model;
  const br::RenderOptions& view;
  const br::NormalImage& normals;
  const br::DepthImage& depth;
  double height_px;
};

// A method of the tables: its name, the paper's column for it, and how it is run. The heights
// meshes are the command's defaults (the paper's adaptive mesh at k = 5/9 for its own method,
// the error-driven mesh within 0.2% of the height for the others), heights in pixels scaled to
// the same highest point.
struct MethodRow {
  std::string name;
  std::string paper_column;  // in the paper's Tables 1 and 2; empty if it has none
  std::function<br::ReliefResult(const MethodCase&)> run;
};

br::ReliefOptions grid_method(br::Method method, double height_px) {
  br::ReliefOptions o;
  o.method = method;
  o.mesh = br::MeshMode::Error;
  o.max_error_fraction = 0.002;
  o.scale.height = height_px;
  return o;
}

// The methods, in the order of the tables. A new method is one row here.
const std::vector<MethodRow>& methods() {
  static const std::vector<MethodRow> rows = {
      {"paper", "Ours",
       [](const MethodCase& c) {
         br::ReliefOptions o;  // adaptive at k = 5/9, gradient energy, plaque
         o.scale.height = c.height_px;
         return br::make_relief(c.normals, o);
       }},
      {"weyrich2007", "Weyrich et al. [20]",
       [](const MethodCase& c) {
         return br::make_relief(c.depth, grid_method(br::Method::Weyrich2007, c.height_px));
       }},
      {"sun2009", "Sun et al. [12]",
       [](const MethodCase& c) {
         return br::make_relief(c.depth, grid_method(br::Method::Sun2009, c.height_px));
       }},
      {"ji2014", "Ji et al. [13]",
       [](const MethodCase& c) {
         return br::make_relief(c.normals, grid_method(br::Method::Ji2014, c.height_px));
       }},
      {"schuller2014", "Schüller et al. [26]",
       [](const MethodCase& c) {
         // The model itself, deformed within a slab of the common height, then meshed like
         // the grid methods from its depth seen from the same view.
         return br::make_relief(c.model, c.view,
                                grid_method(br::Method::Schuller2014, c.height_px));
       }},
  };
  return rows;
}

// The models of the section, with the paper's name for the ones its tables have (Table 1:
// Buddha, Oldman, Dragon, Armadillo; Table 2: Angle, Feline, Armadillo), and the view that shows
// each from the front (the feline's up is -z; Max Planck and the lion face -z). The paper's
// "Oldman" and "Angle" are not among the shared models. Every shared model but the decimated
// copy of the bunny (bunny-libigl.off).
struct MethodModel {
  std::string name, file, paper_name;
  std::string view = "front";
  Eigen::Vector3d up = Eigen::Vector3d::UnitY();
};
const std::vector<MethodModel> kMethodModels = {
    {"armadillo", "armadillo.obj", "Armadillo"},
    {"dragon", "dragon.obj", "Dragon"},
    {"happy-buddha", "happy-buddha.obj", "Buddha"},
    {"feline", "feline.obj", "Feline", "front", -Eigen::Vector3d::UnitZ()},
    {"lucy", "lucy.obj", ""},
    {"bunny", "stanford-bunny.obj", ""},
    {"lion", "lion.off", "", "back"},
    {"nefertiti", "nefertiti-lowres.obj", ""},
    {"demosthenes", "demosthenes-low-res.obj", ""},
    {"max-planck", "max-planck-decimated.obj", "", "back"},
    {"face", "face.obj", ""},
    {"penny", "penny.glb", ""},
};
// Fig. 11's three models: the paper's Table 2 has Angle (not shared), Feline and Armadillo; the
// figure takes the armadillo and the two busts whose terms allow showing them (Nefertiti: public
// domain; Demosthenes: CC BY 4.0, ryanfb's Louvre photoscan).
const std::vector<std::string> kFigureModels = {"nefertiti", "demosthenes", "armadillo"};

// The views of the relief pictures: from below at 55 degrees, lit from the upper left, as
// scripts/methods.sh draws them.
br::RenderOptions figure_view(int size) {
  br::RenderOptions view;
  view.size = size;
  view.margin = 0.02;
  view.flat = true;
  view.use_angles = true;
  view.azimuth_deg = 0;
  view.elevation_deg = -55;
  return view;
}

// Meshes in a grid, `columns` a row, a tenth of the largest apart (examples/side_by_side's
// layout), as one mesh.
br::ReliefMesh grid_of(const std::vector<const br::ReliefMesh*>& meshes, int columns) {
  const int rows = (static_cast<int>(meshes.size()) + columns - 1) / columns;
  double cell_w = 0, largest = 0;
  std::vector<double> row_h(static_cast<std::size_t>(rows), 0.0);
  Eigen::Index nv = 0, nf = 0;
  for (std::size_t k = 0; k < meshes.size(); ++k) {
    const auto& v = meshes[k]->vertices;
    const double w = v.col(0).maxCoeff() - v.col(0).minCoeff();
    const double h = v.col(1).maxCoeff() - v.col(1).minCoeff();
    cell_w = std::max(cell_w, w);
    double& rh = row_h[k / static_cast<std::size_t>(columns)];
    rh = std::max(rh, h);
    largest = std::max({largest, w, h});
    nv += v.rows();
    nf += meshes[k]->triangles.rows();
  }
  const double gap = 0.1 * largest;
  br::ReliefMesh all;
  all.vertices.resize(nv, 3);
  all.triangles.resize(nf, 3);
  nv = nf = 0;
  double top = 0;
  for (std::size_t k = 0; k < meshes.size(); ++k) {
    const br::ReliefMesh& m = *meshes[k];
    const int col = static_cast<int>(k) % columns;
    const std::size_t row = k / static_cast<std::size_t>(columns);
    if (col == 0 && row > 0) top -= row_h[row - 1] + gap;
    const Eigen::RowVector3d offset(col * (cell_w + gap) - m.vertices.col(0).minCoeff(),
                                    top - row_h[row] - m.vertices.col(1).minCoeff(), 0);
    all.vertices.middleRows(nv, m.vertices.rows()) = m.vertices.rowwise() + offset;
    all.triangles.middleRows(nf, m.triangles.rows()) = m.triangles.array() + static_cast<int>(nv);
    nv += m.vertices.rows();
    nf += m.triangles.rows();
  }
  return all;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n == 0 ? 0.0 : n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

struct Input {
  std::string name, file, paper_name;
  std::shared_ptr<const br::ReliefMesh> model;
  std::string view = "front";
  Eigen::Vector3d up = Eigen::Vector3d::UnitY();
};

// One model: every method, timed, measured against the paper's relief; the reliefs kept for the
// figure when the model is one of its.
Json measure_model(const Settings& s, const Input& in, std::vector<br::ReliefMesh>* kept) {
  Json model = {{"name", in.name},
                {"file", in.file},
                {"paper_name", in.paper_name},
                {"view", in.view},
                {"up", {in.up.x(), in.up.y(), in.up.z()}}};
  br::RenderOptions view;
  view.size = s.size;
  view.view = in.view;
  view.up = in.up;
  const auto render_start = Clock::now();
  const br::RenderedModel rendered = br::render_model(*in.model, view);
  const br::DepthImage depth = br::depth_image_of(rendered);
  model["render_seconds"] = seconds_since(render_start);
  model["width"] = rendered.image.width;
  model["height"] = rendered.image.height;
  // The height of the README's figures: a 100 mm plaque 5 mm high.
  const double height_px = 0.05 * std::max(rendered.image.width, rendered.image.height);
  model["relief_height_px"] = height_px;
  const MethodCase c{*in.model, view, rendered.image, depth, height_px};

  std::optional<br::SurfaceDistanceReference> paper_surface;
  br::ReliefMesh paper_relief;
  Json rows = Json::array();
  for (const MethodRow& method : methods()) {
    note(in.name + ": " + method.name + " at " + std::to_string(s.size) + " px");
    Json row = {{"method", method.name}, {"paper_column", method.paper_column}};
    std::vector<double> times;
    br::ReliefResult result;
    for (int i = 0; i < std::max(1, s.repeats); ++i) {
      const auto start = Clock::now();
      result = method.run(c);
      times.push_back(seconds_since(start));
    }
    const br::ReliefLevel& level = result.levels.front();
    row["seconds"] = median(times);
    row["seconds_runs"] = times;
    Json stages = Json::object();
    for (const br::StageTimes* list : {&std::as_const(result).seconds, &level.seconds})
      for (const auto& [stage, seconds] : *list) stages[stage] = seconds;
    row["stage_seconds"] = stages;
    row["mesh"] = br::mesh_mode_name(result.mesh);
    row["vertices"] = level.relief.vertices.rows();
    row["facets"] = level.relief.triangles.rows();
    row["z_max"] = level.z_max;
    row["z_min"] = level.z_min;
    row["warnings"] = level.warnings;
    // Appearance against the rendered normals, for every method alike (the depth methods' own
    // figure would use the depth's normals), at the common height.
    const br::AppearanceError a =
        br::appearance_error(level.relief, rendered.image, {.keep_field = false});
    row["appearance_degrees"] = {{"mean", a.mean}, {"median", a.median}, {"p95", a.p95},
                                 {"max", a.max},   {"rms", a.rms},       {"pixels", a.pixels}};
    if (method.name == "paper") {
      paper_relief = level.relief;
      paper_surface.emplace(paper_relief);
    } else if (paper_surface) {
      // Eq. 8 both ways, each divided by the paper's relief's diagonal; D_H is the larger.
      const auto start = Clock::now();
      const br::SurfaceDistance to_paper = paper_surface->distance_from(level.relief);
      const br::SurfaceDistance from_paper = br::surface_distance(paper_relief, level.relief);
      const double diagonal = to_paper.diagonal;
      row["dh"] = {{"to_paper_max_relative", to_paper.max_relative},
                   {"to_paper_mean_relative", to_paper.mean_relative},
                   {"from_paper_max_relative", from_paper.max / diagonal},
                   {"from_paper_mean_relative", from_paper.mean / diagonal},
                   {"hausdorff_relative", std::max(to_paper.max, from_paper.max) / diagonal},
                   {"diagonal_px", diagonal},
                   {"seconds", seconds_since(start)}};
    }
    if (kept) kept->push_back(level.relief);
    rows.push_back(row);
  }
  model["methods"] = rows;
  return model;
}

}  // namespace

Json measure_methods(const Settings& s, Json& skipped, Json& failures) {
  Json section = {{"size", s.size},
                  {"repeats", std::max(1, s.repeats)},
                  {"height", "0.05 x the image's longer side (a 100 mm plaque 5 mm high)"},
                  {"columns", Json::array()},
                  {"models", Json::array()}};
  for (const MethodRow& m : methods())
    section["columns"].push_back({{"method", m.name}, {"paper_column", m.paper_column}});
  std::vector<Input> inputs;
  if (s.smoke) {
    inputs.push_back({"sphere (synthetic)", "uv_sphere(48, 24)", "",
                      std::make_shared<const br::ReliefMesh>(br::uv_sphere(48, 24))});
  } else {
    for (const MethodModel& m : kMethodModels) {
      if (!s.models.empty() &&
          std::find(s.models.begin(), s.models.end(), m.file) == s.models.end())
        continue;
      const fs::path path = fs::path(s.data) / "models" / m.file;
      std::error_code ec;
      if (!fs::is_regular_file(path, ec)) {
        skipped.push_back(
            {{"section", "methods"}, {"model", m.name}, {"reason", "absent: " + path.string()}});
        note("skipped " + m.name + " (methods): absent");
        continue;
      }
      try {
        inputs.push_back({m.name, "models/" + m.file, m.paper_name,
                          std::make_shared<const br::ReliefMesh>(br::read_mesh(path.string())),
                          m.view, m.up});
      } catch (const br::Error& e) {
        skipped.push_back({{"section", "methods"},
                           {"model", m.name},
                           {"reason", std::string("cannot be read: ") + e.what()}});
      }
    }
  }
  // Fig. 11: the figure's models that are here, in its order (the smoke input stands for all).
  std::vector<std::string> figure;
  for (const std::string& name : kFigureModels)
    if (std::any_of(inputs.begin(), inputs.end(), [&](const Input& in) { return in.name == name; }))
      figure.push_back(name);
  if (s.smoke) figure = {inputs.front().name};
  std::vector<std::vector<br::ReliefMesh>> figure_reliefs(figure.size());
  for (const Input& in : inputs) {
    const auto at = std::find(figure.begin(), figure.end(), in.name);
    std::vector<br::ReliefMesh>* kept =
        at == figure.end() ? nullptr
                           : &figure_reliefs[static_cast<std::size_t>(at - figure.begin())];
    try {
      section["models"].push_back(measure_model(s, in, kept));
    } catch (const std::exception& e) {
      failures.push_back({{"section", "methods"}, {"model", in.name}, {"error", e.what()}});
      note("FAILED " + in.name + " (methods): " + e.what());
      if (kept) kept->clear();
    }
  }
  std::vector<const br::ReliefMesh*> cells;
  Json figure_models = Json::array();
  for (std::size_t i = 0; i < figure.size(); ++i) {
    if (figure_reliefs[i].size() != methods().size()) continue;
    figure_models.push_back(figure[i]);
    for (const br::ReliefMesh& m : figure_reliefs[i]) cells.push_back(&m);
  }
  if (!cells.empty()) {
    const std::string file = "pictures/methods-fig11.png";
    const int columns = static_cast<int>(methods().size());
    br::write_mesh_preview((fs::path(s.out) / file).string(), grid_of(cells, columns),
                           figure_view(std::clamp(s.picture_size * columns, 256, 1200)));
    section["fig11"] = {{"picture", file}, {"models", figure_models}, {"columns", columns}};
  }
  return section;
}

}  // namespace paper
