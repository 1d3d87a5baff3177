#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ostream>

#include "basrelief/export.h"
#include "basrelief/geometry.h"
#include "core/atomic_file.h"
#include "core/image_codec.h"

namespace basrelief {

namespace {

void require_png(const std::string& path) {
  if (detail::lower_extension(path) != ".png")
    throw InvalidInputError("cannot write '" + path + "': images are written as .png");
}

}  // namespace

double write_heightmap(std::ostream& out, const ReliefMesh& relief, int width, int height,
                       const HeightmapUnits& units) {
  if (width < 1 || height < 1)
    throw InvalidInputError("a heightmap needs at least 1 x 1 pixels (got " +
                            std::to_string(width) + " x " + std::to_string(height) + ")");
  const std::vector<double> z = sample_heights_at_pixels(relief, width, height, 0.0);
  const double top = std::max(0.0, *std::max_element(z.begin(), z.end()));
  std::vector<std::uint16_t> image(z.size());
  for (std::size_t i = 0; i < z.size(); ++i) {
    const double v = top > 0 ? std::clamp(z[i] / top, 0.0, 1.0) : 0.0;
    image[i] = static_cast<std::uint16_t>(std::lround(v * 65535.0));
  }
  detail::ImageSamples samples = detail::packed_samples(width, height, 1, image.data());
  char black[32], white[32];
  std::snprintf(black, sizeof black, "%.9g", units.z_offset + 0.0);  // + 0.0: no "-0"
  std::snprintf(white, sizeof white, "%.9g", top * units.z_scale + units.z_offset);
  samples.text = {{"basrelief:units", units.units},
                  {"basrelief:z_black", black},
                  {"basrelief:z_white", white},
                  {"Comment", std::string("heightmap: black = ") + black + " " + units.units +
                                  ", white = " + white + " " + units.units + ", linear"}};
  detail::write_image(out, detail::FileFormat::Png, samples, "the heightmap");
  return top;
}

double write_heightmap(const std::string& path, const ReliefMesh& relief, int width, int height,
                       const HeightmapUnits& units) {
  require_png(path);
  double top = 0;
  detail::write_file_atomically(
      path, [&](std::ostream& out) { top = write_heightmap(out, relief, width, height, units); });
  return top;
}

void write_mesh_preview(std::ostream& out, const ReliefMesh& mesh, const RenderOptions& view) {
  const RenderedModel rendered = render_model(mesh, view);
  const NormalImage& image = rendered.image;
  const Eigen::Vector3f light = Eigen::Vector3f(-1.0f, 1.0f, 1.5f).normalized();
  std::vector<std::uint8_t> picture(image.pixel_count());
  for (std::size_t i = 0; i < picture.size(); ++i) {
    const float shade =
        image.foreground[i] ? 0.12f + 0.88f * std::max(0.0f, image.normals[i].dot(light)) : 1.0f;
    picture[i] = static_cast<std::uint8_t>(std::lround(255.0f * shade));
  }
  detail::write_image(out, detail::FileFormat::Png,
                      detail::packed_samples(image.width, image.height, 1, picture.data()),
                      "the preview");
}

void write_mesh_preview(const std::string& path, const ReliefMesh& mesh,
                        const RenderOptions& view) {
  require_png(path);
  detail::write_file_atomically(path,
                                [&](std::ostream& out) { write_mesh_preview(out, mesh, view); });
}

}  // namespace basrelief
