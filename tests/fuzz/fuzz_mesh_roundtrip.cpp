// libFuzzer harness: mesh writing and reading back (issue 9). The bytes make a small mesh
// (coordinates from a small grid, so that vertices and triangles repeat, or any double at all;
// indices in range, or now and then any int, which writing must refuse); it is written as STL,
// PLY or OBJ and read back. The file must hold the same
// triangles as the mesh (coordinates as the format stores them: float for STL and PLY, exact for
// OBJ), less those with a repeated corner and repeats; or, when none is left or a coordinate is
// not finite there, reading must refuse it with InvalidInputError.
#include <fuzzer/FuzzedDataProvider.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <set>
#include <vector>

#include "basrelief/export.h"
#include "basrelief/io.h"
#include "fuzz_util.h"

namespace br = basrelief;

namespace {

using Corner = std::array<double, 3>;
using Triangle = std::array<Corner, 3>;

// Rotated to start at its smallest corner, keeping its orientation.
Triangle rotated(Triangle t) {
  std::rotate(t.begin(), std::min_element(t.begin(), t.end()), t.end());
  return t;
}

std::array<Corner, 3> sorted(Triangle t) {
  std::sort(t.begin(), t.end());
  return t;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzedDataProvider in(data, size);
  static const char* const kExtensions[] = {".stl", ".ply", ".obj"};
  const int format = in.ConsumeIntegralInRange(0, 2);
  const bool as_float = format != 2;
  const int nv = in.ConsumeIntegralInRange(1, 24);
  const int nf = in.ConsumeIntegralInRange(0, 40);
  br::ReliefMesh mesh;
  mesh.vertices.resize(nv, 3);
  for (int v = 0; v < nv; ++v)
    for (int k = 0; k < 3; ++k)
      mesh.vertices(v, k) = in.ConsumeBool()
                                ? in.ConsumeIntegralInRange(-2, 2) * 0.5
                                : std::bit_cast<double>(in.ConsumeIntegral<std::uint64_t>());
  mesh.triangles.resize(nf, 3);
  bool in_range = true;
  for (int f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      const bool any = in.ConsumeIntegralInRange(0, 15) == 0;
      mesh.triangles(f, k) = any ? in.ConsumeIntegral<int>() : in.ConsumeIntegralInRange(0, nv - 1);
      in_range = in_range && mesh.triangles(f, k) >= 0 && mesh.triangles(f, k) < nv;
    }
  const br::fuzz::Scratch file(kExtensions[format]);
  if (!in_range) {
    try {
      br::write_mesh(file.path, mesh);
    } catch (const br::InvalidInputError&) {
      return 0;
    }
    std::abort();  // wrote a mesh whose triangles refer to vertices it does not have
  }

  // What the file should hold.
  auto stored = [&](int v) {
    Corner c;
    for (int k = 0; k < 3; ++k)
      c[k] = as_float ? static_cast<double>(static_cast<float>(mesh.vertices(v, k)))
                      : mesh.vertices(v, k);
    return c;
  };
  bool finite = true;
  for (int v = 0; v < nv; ++v) {
    bool used = format != 0;  // STL holds only the vertices of triangles
    for (int f = 0; f < nf && !used; ++f)
      used = mesh.triangles(f, 0) == v || mesh.triangles(f, 1) == v || mesh.triangles(f, 2) == v;
    if (!used) continue;
    for (double x : stored(v)) finite = finite && std::isfinite(x);
  }
  std::vector<Triangle> want;
  std::set<std::array<Corner, 3>> seen;
  for (int f = 0; f < nf; ++f) {
    const Triangle t = {stored(mesh.triangles(f, 0)), stored(mesh.triangles(f, 1)),
                        stored(mesh.triangles(f, 2))};
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;
    if (!seen.insert(sorted(t)).second) continue;
    want.push_back(rotated(t));
  }
  std::sort(want.begin(), want.end());

  try {
    br::write_mesh(file.path, mesh);
  } catch (const br::Error&) {
    return 0;  // refusing to write is allowed (a mesh that cannot be stored)
  }
  br::ReliefMesh back;
  try {
    back = br::read_mesh(file.path);
  } catch (const br::InvalidInputError&) {
    if (finite && !want.empty()) std::abort();  // a good mesh was refused
    return 0;
  }
  if (!finite || want.empty()) std::abort();  // a bad mesh was accepted
  std::vector<Triangle> got;
  for (Eigen::Index f = 0; f < back.triangles.rows(); ++f) {
    Triangle t;
    for (int k = 0; k < 3; ++k)
      for (int a = 0; a < 3; ++a) t[k][a] = back.vertices(back.triangles(f, k), a);
    got.push_back(rotated(t));
  }
  std::sort(got.begin(), got.end());
  if (got != want) std::abort();
  return 0;
}
