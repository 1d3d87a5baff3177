// schuller2014 on the shared models: the deformation's stages, solver figures and appearance at
// the vertices. Usage: bench_schuller [--size N] [--no-order] [--tolerance T] [MODEL...]
// (default: every model in ../shared/data/models). One process per run is not needed here: the
// figures are times and counts, not peak memory.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "basrelief/io.h"
#include "basrelief/schuller2014.h"

namespace fs = std::filesystem;
namespace br = basrelief;

int main(int argc, char** argv) {
  br::RenderOptions view;
  br::Schuller2014Options options;
  std::vector<fs::path> models;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--size" && i + 1 < argc) {
      view.size = std::stoi(argv[++i]);
    } else if (a == "--no-order") {
      options.depth_order = false;
    } else if (a == "--tolerance" && i + 1 < argc) {
      options.solver.tolerance = std::stod(argv[++i]);
    } else if (a == "--rho" && i + 1 < argc) {
      options.solver.rho = std::stod(argv[++i]);
    } else if (a == "--relaxation" && i + 1 < argc) {
      options.solver.relaxation = std::stod(argv[++i]);
    } else if (a == "--iterations" && i + 1 < argc) {
      options.solver.max_iterations = std::stoi(argv[++i]);
    } else {
      models.emplace_back(a);
    }
  }
  if (models.empty()) {
    const fs::path dir = fs::path(BASRELIEF_DATA_DIR) / "models";
    if (!fs::exists(dir)) {
      std::fprintf(stderr, "no models: %s is not there\n", dir.c_str());
      return 0;
    }
    for (const auto& entry : fs::directory_iterator(dir))
      if (br::is_model_path(entry.path().string())) models.push_back(entry.path());
    std::sort(models.begin(), models.end());
  }
  std::printf(
      "| model | vertices | visible | order rows | iterations | polished | visibility s | "
      "setup s | factor s | iterate s | total s | normal deviation deg | energy |\n"
      "|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const fs::path& path : models) {
    try {
      const br::ReliefMesh mesh = br::read_mesh(path.string());
      const auto start = std::chrono::steady_clock::now();
      const br::Schuller2014Result r = br::schuller2014(mesh, view, options);
      const double total =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      const br::AmsSolution& s = r.solution;
      std::printf(
          "| %s | %lld | %zu | %zu | %d%s | %s | %.2f | %.2f | %.2f | %.2f | %.2f | %.1f | %.5g "
          "|\n",
          path.stem().c_str(), static_cast<long long>(mesh.vertices.rows()), r.visible_vertices,
          r.order_constraints, s.iterations, s.converged ? "" : " (limit)",
          s.polished ? "yes" : "no", r.visibility_seconds, s.setup_seconds, s.factor_seconds,
          s.iterate_seconds, total, r.mean_normal_deviation_deg, s.energy);
      std::fflush(stdout);
    } catch (const std::exception& e) {
      std::printf("| %s | error: %s |\n", path.stem().c_str(), e.what());
    }
  }
  return 0;
}
