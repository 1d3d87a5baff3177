// libFuzzer harness: depth image and mask decoding from memory (decode_depth_image, image_kind,
// mask file bytes), then make_relief on the small depth image with each method (issue 11). The
// first byte picks invert, the depth scale (automatic or one of three), and whether a mask is
// given; with a mask, the next two bytes give its length and it follows. The second byte picks
// the method, the mesh mode (full or error), cutout, solid and the filters. Images above 64 x 64
// pixels are refused by the size limit. A decoded depth image must hold finite heights, 0 on the
// background, and a mask of its size; each relief must be finite, its triangles valid indices;
// a solid must be closed. Anything else must be one of the library's errors.
#include <cmath>
#include <cstdint>
#include <cstdlib>

#include "basrelief/io.h"
#include "basrelief/pipeline.h"
#include "fuzz_util.h"

namespace br = basrelief;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return 0;
  const int choice = data[0], mode = data[1];
  data += 2;
  size -= 2;
  br::DepthLoadOptions options;
  options.max_pixels = 64 * 64;
  options.invert = choice & 1;
  const double scales[] = {0, 1, 1e-3, 1e6};
  options.depth_scale = scales[(choice >> 1) & 3];
  if ((choice & 0x20) && !br::fuzz::take_mask(data, size, options.mask_file_bytes)) return 0;
  try {
    (void)br::image_kind(data, size, options.max_pixels);
  } catch (const br::Error&) {
  }
  br::DepthImage depth;
  try {
    depth = br::decode_depth_image(data, size, options);
  } catch (const br::Error&) {
    return 0;
  }
  if (depth.width < 2 || depth.height < 2 || depth.pixel_count() > options.max_pixels ||
      depth.heights.size() != depth.pixel_count() || depth.foreground.size() != depth.pixel_count())
    std::abort();
  for (std::size_t i = 0; i < depth.pixel_count(); ++i)
    if (!std::isfinite(depth.heights[i]) || (!depth.foreground[i] && depth.heights[i] != 0))
      std::abort();

  br::ReliefOptions relief;
  relief.method = static_cast<br::Method>(mode & 3);
  relief.mesh = (mode & 4) ? br::MeshMode::Error : br::MeshMode::Full;
  if (relief.method == br::Method::Paper && (mode & 0x40)) relief.mesh = br::MeshMode::Adaptive;
  relief.cutout = mode & 8;
  relief.solid = mode & 16;
  if (mode & 32) {
    relief.depth_filter.blur_sigma = 1.5;
    relief.depth_filter.gamma = 0.7;
  }
  if (relief.mesh == br::MeshMode::Error) relief.max_error_fraction = 0.02;
  // Both diagonal rules of the error mesh (mode bit 0x40 is the adaptive mesh's, for Paper only).
  if (relief.method != br::Method::Paper && (mode & 0x40))
    relief.triangulation = br::ErrorMeshTriangulation::Delaunay;
  relief.cvt_iterations = 2;
  relief.params.max_iterations = 500;
  relief.weyrich.max_iterations = 500;
  try {
    const br::ReliefResult result = br::make_relief(depth, relief);
    for (const br::ReliefLevel& level : result.levels) {
      br::fuzz::check_mesh(level.relief, relief.solid);
      if (!level.heights.allFinite()) std::abort();
    }
  } catch (const br::InvalidInputError&) {
  } catch (const br::SolverError&) {
  }
  return 0;
}
