// Error against facet count (issue 5): for shared normal maps and models rendered from
// ../shared/data/models, both energies, the adaptive mesh at k = 1/2, 5/9, 5/7 and the
// error-driven mesh at the same facet counts, each against the full-resolution relief of the same
// energy. Each run is what `basrelief relief` does (load, make_relief, write) through the library,
// in a forked child. Prints a table and writes an SVG plot (RMS error against object facets).
//
//   bench_error [--plot FILE.svg] [--quick]
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "bench_util.h"

namespace br = basrelief;

namespace {

struct Point {
  std::string input, energy, method;
  double facets, rms, max, seconds;
};

// A minimal SVG line plot: x = facets (log), y = RMS error in % (log), one colour per input.
void write_plot(const std::string& path, const std::vector<Point>& points) {
  const double w = 900, h = 600, left = 80, right = 220, top = 30, bottom = 60;
  double x0 = 1e300, x1 = 0, y0 = 1e300, y1 = 0;
  for (const auto& p : points) {
    x0 = std::min(x0, p.facets);
    x1 = std::max(x1, p.facets);
    y0 = std::min(y0, p.rms);
    y1 = std::max(y1, p.rms);
  }
  x0 = std::pow(10, std::floor(std::log10(x0)));
  x1 = std::pow(10, std::ceil(std::log10(x1)));
  y0 = std::pow(10, std::floor(std::log10(y0)));
  y1 = std::pow(10, std::ceil(std::log10(y1)));
  auto X = [&](double v) {
    return left + (w - left - right) * std::log10(v / x0) / std::log10(x1 / x0);
  };
  auto Y = [&](double v) {
    return h - bottom - (h - top - bottom) * std::log10(v / y0) / std::log10(y1 / y0);
  };
  std::ofstream svg(path);
  svg << "<svg xmlns='http://www.w3.org/2000/svg' width='" << w << "' height='" << h
      << "' font-family='sans-serif' font-size='12'>\n"
      << "<rect width='100%' height='100%' fill='white'/>\n";
  for (double v = x0; v <= x1 * 1.0001; v *= 10)
    svg << "<line x1='" << X(v) << "' y1='" << top << "' x2='" << X(v) << "' y2='" << h - bottom
        << "' stroke='#ddd'/><text x='" << X(v) - 15 << "' y='" << h - bottom + 18 << "'>" << v
        << "</text>\n";
  for (double v = y0; v <= y1 * 1.0001; v *= 10)
    svg << "<line x1='" << left << "' y1='" << Y(v) << "' x2='" << w - right << "' y2='" << Y(v)
        << "' stroke='#ddd'/><text x='" << 10 << "' y='" << Y(v) + 4 << "'>" << v << "%</text>\n";
  svg << "<text x='" << (w - right) / 2 << "' y='" << h - 15 << "'>facets</text>\n"
      << "<text x='10' y='18'>RMS height error against the full-resolution relief (% of its "
         "range)</text>\n";
  const char* colours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd",
                           "#ff7f0e", "#8c564b", "#e377c2", "#17becf"};
  std::vector<std::string> inputs;
  for (const auto& p : points)
    if (std::find(inputs.begin(), inputs.end(), p.input) == inputs.end()) inputs.push_back(p.input);
  int legend = 0;
  for (std::size_t i = 0; i < inputs.size(); ++i)
    for (const char* method : {"adaptive", "error"})
      for (const char* energy : {"gradient", "paper"}) {
        std::string line;
        for (const auto& p : points)
          if (p.input == inputs[i] && p.method == method && p.energy == energy)
            line += std::to_string(X(p.facets)) + "," + std::to_string(Y(p.rms)) + " ";
        if (line.empty()) continue;
        const std::string dash = std::string(energy) == "paper" ? " stroke-dasharray='4 3'" : "";
        svg << "<polyline fill='none' stroke='" << colours[i % 8] << "' stroke-width='"
            << (std::string(method) == "error" ? 2.5 : 1.2) << "'" << dash << " points='" << line
            << "'/>\n";
        svg << "<text x='" << w - right + 10 << "' y='" << top + 14 * legend++ << "' fill='"
            << colours[i % 8] << "'>" << inputs[i] << " " << method << " " << energy << "</text>\n";
      }
  svg << "</svg>\n";
}

}  // namespace

int run(int argc, char** argv) {
  std::string plot = "bench_error.svg";
  bool quick = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--plot") && i + 1 < argc)
      plot = argv[++i];
    else if (!std::strcmp(argv[i], "--quick"))
      quick = true;
    else {
      std::fprintf(stderr, "usage: bench_error [--plot FILE.svg] [--quick]\n");
      return 2;
    }
  }
  const std::string data = BASRELIEF_DATA_DIR;
  const bench::TempDir dir;
  const std::string mesh = dir / "relief.ply";
  struct Input {
    std::string name, image;
    br::LoadOptions load;  // the mask of a shared map
  };
  std::vector<Input> inputs;
  for (const char* map :
       {"bini/Fig5_owl", "bini/Fig6_bunny", "bini/Fig1_thinker", "diligent/buddha"}) {
    const std::string folder = data + "/normal_maps/" + map;
    if (std::filesystem::exists(folder + "/normal_map.png")) {
      Input in{map, folder + "/normal_map.png", {}};
      in.load.mask_path = folder + "/mask.png";
      inputs.push_back(in);
    }
    if (quick) break;
  }
  for (const char* model : {"armadillo", "nefertiti-lowres"}) {
    const std::string path = data + "/models/" + model + ".obj";
    if (!std::filesystem::exists(path)) continue;
    const std::string png = dir / (std::string(model) + ".png");
    bench::write_input(png, 1024, path);
    inputs.push_back({std::string(model) + " (1024 px)", png, {}});
    if (quick) break;
  }
  if (inputs.empty()) {
    std::fprintf(stderr, "bench_error: no inputs under %s\n", data.c_str());
    return 1;
  }
  std::printf(
      "basrelief error against facets: beta 0.1, delta 15, plaque; errors against the "
      "full-resolution relief of the\n"
      "same energy, in %% of its height range; seconds are whole runs of the pipeline, load to "
      "write, in-process (adaptive: the\n"
      "reference solve of compare_with_full is not counted; error: full solve + meshing); "
      "machine: %ld cores\n\n",
      sysconf(_SC_NPROCESSORS_ONLN));
  std::printf(
      "| input | energy | k | facets | adaptive RMS | adaptive max | adaptive s | error-driven RMS "
      "| error-driven max | error-driven s |\n");
  std::printf("|---|---|---|---:|---:|---:|---:|---:|---:|---:|\n");
  std::vector<Point> points;
  for (const Input& in : inputs) {
    for (const char* energy : {"gradient", "paper"}) {
      for (const char* k : {"1/2", "5/9", "5/7"}) {
        br::ReliefOptions adaptive;
        adaptive.params.energy =
            std::string(energy) == "paper" ? br::Energy::Paper : br::Energy::Gradient;
        adaptive.levels = {br::parse_density_level(k)};
        adaptive.compare_with_full = true;
        const bench::Sample a = bench::run_relief(in.image, in.load, adaptive, mesh);
        const double a_seconds = a.at("total") - a.at("full_reference");
        br::ReliefOptions error;
        error.params = adaptive.params;
        error.mesh = br::MeshMode::Error;
        error.triangles = static_cast<std::size_t>(a.facets);
        const bench::Sample e = bench::run_relief(in.image, in.load, error, mesh);
        if (!a.error_vs_full || !e.error_vs_full) {
          std::fprintf(stderr, "bench_error: a run did not state its error against full\n");
          return 1;
        }
        points.push_back({in.name, energy, "adaptive", static_cast<double>(a.facets),
                          100 * a.error_vs_full->rms, 100 * a.error_vs_full->max, a_seconds});
        points.push_back({in.name, energy, "error", static_cast<double>(e.facets),
                          100 * e.error_vs_full->rms, 100 * e.error_vs_full->max, e.at("total")});
        std::printf("| %s | %s | %s | %ld | %.3f%% | %.2f%% | %.2f | %.4f%% | %.3f%% | %.2f |\n",
                    in.name.c_str(), energy, k, a.facets, points[points.size() - 2].rms,
                    points[points.size() - 2].max, a_seconds, points.back().rms, points.back().max,
                    points.back().seconds);
        std::fflush(stdout);
      }
    }
  }
  write_plot(plot, points);
  std::printf("\nplot: %s\n", plot.c_str());
  return 0;
}

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_error: %s\n", e.what());
    return 1;
  }
}
