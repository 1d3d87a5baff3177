// libFuzzer harness: normal image and mask decoding, then the pipeline on the small image
// (issue 9). The first byte picks the image's extension and whether a mask is given; with a
// mask, the next two bytes give its length and it follows. Images above 64 x 64 pixels are
// refused by the size limit, as the CLI refuses ones above --max-pixels. A decoded image must
// hold unit normals and a mask of its size; the full-grid and the adaptive relief built from it
// must be finite (or the stage must refuse with one of the library's errors).
//
// TODO: decode from memory with decode_normal_image(data, size, options, report) once it is in
// main (the io helper adds it); until then the bytes go through a scratch file.
#include <cmath>
#include <cstdint>
#include <cstdlib>

#include "basrelief/features.h"
#include "basrelief/io.h"
#include "basrelief/reconstruct.h"
#include "basrelief/sampling.h"
#include "fuzz_util.h"

namespace br = basrelief;

namespace {

void check_relief(const br::PlanarMesh& mesh) {
  br::ReliefParams params;
  params.max_iterations = 500;
  try {
    const Eigen::VectorXd z = br::reconstruct_heights(mesh, params);
    if (z.size() != mesh.vertices.rows() || !z.allFinite()) std::abort();
  } catch (const br::SolverError&) {
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  static const char* const kExtensions[] = {".png", ".tif", ".exr", ".png"};
  const int choice = data[0];
  ++data;
  --size;
  br::LoadOptions options;
  options.max_pixels = 64 * 64;
  options.normal_y = static_cast<br::NormalY>((choice >> 2) % 3);
  const br::fuzz::Scratch image_file(kExtensions[choice % 4]);
  const br::fuzz::Scratch mask_file(".png");
  if (choice & 0x20) {
    if (size < 2) return 0;
    const std::size_t mask_size = std::min<std::size_t>(data[0] | (data[1] << 8), size - 2);
    br::fuzz::write_file(mask_file.path, data + 2, mask_size);
    options.mask_path = mask_file.path;
    data += 2 + mask_size;
    size -= 2 + mask_size;
  }
  br::fuzz::write_file(image_file.path, data, size);
  br::NormalImage image;
  try {
    image = br::load_normal_image(image_file.path, options);
  } catch (const br::Error&) {
    return 0;
  }
  if (image.width < 1 || image.height < 1 || image.pixel_count() > options.max_pixels ||
      image.normals.size() != image.pixel_count() || image.foreground.size() != image.pixel_count())
    std::abort();
  for (const Eigen::Vector3f& n : image.normals)
    if (!(std::abs(n.norm() - 1) < 1e-3f) || !(n.z() > 0)) std::abort();

  try {
    check_relief(br::full_grid_mesh(image));
  } catch (const br::InvalidInputError&) {
  }
  try {
    const br::FeatureMap features = br::detect_features(image);
    const std::vector<float> rho =
        br::density_from_distance(br::feature_distance(features), 5.0 / 9);
    br::AdaptiveMeshOptions adaptive;
    adaptive.cvt_iterations = 2;
    check_relief(br::adaptive_mesh(image, rho, adaptive));
  } catch (const br::InvalidInputError&) {
  }
  return 0;
}
