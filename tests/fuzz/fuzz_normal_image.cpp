// libFuzzer harness: normal image and mask decoding from memory (decode_normal_image, mask file
// bytes), then the pipeline (make_relief) on the small image (issue 9). The first byte picks the
// y convention and whether a mask is given; with a mask, the next two bytes give its length and it
// follows; the second byte picks the mesh mode, cutout and solid, and ji2014 with its style,
// outline and layers. Images above 64 x 64 pixels are
// refused by the size limit, as the CLI refuses ones above --max-pixels. A decoded image must hold
// unit normals facing the viewer and a mask of its size; each relief must be finite, its triangles
// valid indices; a solid must be closed (every edge used twice). Anything else must be one of the
// library's errors.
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
  br::LoadOptions options;
  options.max_pixels = 64 * 64;
  options.normal_y = static_cast<br::NormalY>((choice >> 2) % 3);
  if ((choice & 0x20) && !br::fuzz::take_mask(data, size, options.mask_file_bytes)) return 0;
  br::NormalImage image;
  try {
    image = br::decode_normal_image(data, size, options);
  } catch (const br::Error&) {
    return 0;
  }
  if (image.width < 1 || image.height < 1 || image.pixel_count() > options.max_pixels ||
      image.normals.size() != image.pixel_count() || image.foreground.size() != image.pixel_count())
    std::abort();
  for (const Eigen::Vector3f& n : image.normals)
    if (!(std::abs(n.norm() - 1) < 1e-3f) || !(n.z() > 0)) std::abort();

  br::ReliefOptions relief;
  relief.mesh = static_cast<br::MeshMode>(mode % 3);
  relief.cutout = mode & 4;
  relief.solid = mode & 8;
  relief.cvt_iterations = 2;
  if (relief.mesh == br::MeshMode::Error) relief.max_error_fraction = 0.02;
  relief.params.max_iterations = 500;
  // The normal-image methods: the paper's, or ji2014 on the grid meshes (style, outline, layers
  // from the image's own bytes).
  if (relief.mesh != br::MeshMode::Adaptive && (mode & 16)) {
    relief.method = br::Method::Ji2014;
    relief.ji.style = (mode & 32) ? 0.6 : 0.0;
    relief.ji.outline = (mode & 64) ? br::Ji2014Outline::Free : br::Ji2014Outline::Zero;
    relief.ji.max_iterations = 500;
    if (mode & 128) {
      relief.ji.layers.resize(image.pixel_count());
      for (std::size_t i = 0; i < image.pixel_count(); ++i)
        relief.ji.layers[i] = image.normals[i].x() > 0 ? 1 : 0;
    }
  }
  try {
    const br::ReliefResult result = br::make_relief(image, relief);
    for (const br::ReliefLevel& level : result.levels) {
      br::fuzz::check_mesh(level.relief, relief.solid);
      if (!level.heights.allFinite()) std::abort();
    }
  } catch (const br::InvalidInputError&) {
  } catch (const br::SolverError&) {
  }
  return 0;
}
