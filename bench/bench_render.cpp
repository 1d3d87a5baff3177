// Render benchmark (issue 4): ray-casting normal images of the largest shared models and of a
// synthetic 1M-triangle sphere at 1024 and 2048 px, and the preview of a relief. In-process,
// medians of N runs (model reading timed apart).
//
//   bench_render [--repeats N]
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "basrelief/export.h"
#include "basrelief/features.h"
#include "basrelief/io.h"
#include "basrelief/reconstruct.h"
#include "basrelief/render.h"
#include "basrelief/sampling.h"
#include "bench_util.h"

namespace br = basrelief;

namespace {

template <class F>
double median_seconds(int repeats, F&& f) {
  std::vector<double> t;
  for (int i = 0; i < repeats; ++i) {
    const auto start = std::chrono::steady_clock::now();
    f();
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  return bench::median(t);
}

}  // namespace

int main(int argc, char** argv) {
  int repeats = 5;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--repeats") && i + 1 < argc)
      repeats = std::max(1, std::atoi(argv[++i]));
    else {
      std::fprintf(stderr, "usage: bench_render [--repeats N]\n");
      return 2;
    }
  }
  std::printf("basrelief render benchmark: medians of %d runs; machine: %ld cores\n\n", repeats,
              sysconf(_SC_NPROCESSORS_ONLN));
  std::printf(
      "| model | triangles | read s | render 1024 s | render 2048 s "
      "|\n|---|---:|---:|---:|---:|\n");
  struct Model {
    std::string name;
    br::ReliefMesh mesh;
    double read = 0;
  };
  std::vector<Model> models;
  const std::string root = std::string(BASRELIEF_DATA_DIR) + "/models/";
  for (const char* name : {"armadillo.obj", "dragon.obj", "happy-buddha.obj", "lucy.obj"}) {
    if (!std::filesystem::exists(root + name)) continue;
    Model m{name, {}, 0};
    m.read = median_seconds(1, [&] { m.mesh = br::read_mesh(root + name); });
    models.push_back(std::move(m));
  }
  models.push_back({"synthetic sphere", br::uv_sphere(1000, 501), 0});
  for (const Model& m : models) {
    double t[2];
    int k = 0;
    for (int size : {1024, 2048}) {
      br::RenderOptions o;
      o.size = size;
      t[k++] = median_seconds(repeats, [&] { (void)br::render_model(m.mesh, o); });
    }
    std::printf("| %s | %ld | %.3f | %.3f | %.3f |\n", m.name.c_str(),
                static_cast<long>(m.mesh.triangles.rows()), m.read, t[0], t[1]);
    std::fflush(stdout);
  }
  // Preview of a relief: the first shared model (or the sphere) at 1024 px, adaptive, as a solid.
  const br::NormalImage image = br::render_model(models.front().mesh, {}).image;
  const br::PlanarMesh planar = br::adaptive_mesh(
      image,
      br::density_from_distance(br::feature_distance(br::detect_features(image)), 5.0 / 9.0));
  const br::ReliefMesh solid =
      br::make_solid(br::lift(planar, br::reconstruct_heights(planar, {})), 5.0);
  const auto out = std::filesystem::temp_directory_path() /
                   ("basrelief-bench-preview-" + std::to_string(getpid()) + ".png");
  for (bool oblique : {false, true}) {
    const br::RenderOptions view = br::relief_preview_view(oblique, 1024);
    const double t =
        median_seconds(repeats, [&] { br::write_mesh_preview(out.string(), solid, view); });
    std::printf("%s preview of the %s relief (%ld triangles), 1024 px, PNG written: %.3f s\n",
                oblique ? "oblique" : "front", models.front().name.c_str(),
                static_cast<long>(solid.triangles.rows()), t);
  }
  std::filesystem::remove(out);
  return 0;
}
