// libFuzzer harness: model reading and rendering (issue 9). The first byte picks the format;
// the rest is the file. A model that reads must be well formed and render at 32 px, with unit
// normals on the object; anything else must be one of the library's errors.
#include <cmath>
#include <cstdint>
#include <cstdlib>

#include "basrelief/io.h"
#include "basrelief/render.h"
#include "fuzz_util.h"

namespace br = basrelief;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  static const char* const kExtensions[] = {".ply", ".stl", ".off", ".obj", ".glb", ".gltf"};
  const br::fuzz::Scratch file(kExtensions[data[0] % 6]);
  br::fuzz::write_file(file.path, data + 1, size - 1);
  br::ReliefMesh mesh;
  try {
    mesh = br::read_mesh(file.path);
  } catch (const br::Error&) {
    return 0;
  }
  const auto nv = mesh.vertices.rows();
  if (mesh.triangles.rows() == 0 || !mesh.vertices.allFinite() || mesh.triangles.minCoeff() < 0 ||
      mesh.triangles.maxCoeff() >= nv)
    std::abort();  // read_mesh returned a mesh that breaks its contract
  br::RenderOptions view;
  view.size = 32;
  view.use_angles = (data[0] / 6) % 2;
  view.azimuth_deg = 37;
  view.elevation_deg = 21;
  try {
    const br::RenderedModel r = br::render_model(mesh, view);
    for (std::size_t i = 0; i < r.image.pixel_count(); ++i) {
      if (!r.image.foreground[i]) continue;
      const float len = r.image.normals[i].norm();
      if (!(std::abs(len - 1) < 1e-3f) || !std::isfinite(r.depth[i])) std::abort();
    }
  } catch (const br::Error&) {
  }
  return 0;
}
