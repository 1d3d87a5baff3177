// Heat maps of an error: a colour scale with round ticks, a small z-buffered rasteriser for a
// mesh coloured per vertex, and a colour bar with its numbers drawn beside the picture.
#include "basrelief/heatmap.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <ostream>

#include "core/atomic_file.h"
#include "core/opencv_module.h"

namespace basrelief {

namespace {

// The 256 colours of OpenCV's Turbo map, as RGB; built once (thread-safe static init).
const std::array<std::array<std::uint8_t, 3>, 256>& turbo() {
  static const auto table = [] {
    std::array<std::array<std::uint8_t, 3>, 256> t{};
    detail::opencv_ops("colour a heat map").turbo(t[0].data());
    return t;
  }();
  return table;
}

void check_path(const std::string& path) {
  if (detail::lower_extension(path) != ".png")
    throw InvalidInputError("cannot write '" + path + "': heat maps are written as .png");
}

void check_size(const HeatmapOptions& options) {
  if (options.size < 16 || options.size > 16384)
    throw InvalidInputError("a heat map's size must be 16 to 16384 pixels", "size");
}

}  // namespace

ColourScale colour_scale(const std::vector<double>& values, double max_value) {
  ColourScale s;
  s.lo = 0;
  if (max_value > 0 && std::isfinite(max_value)) {
    s.hi = max_value;
  } else {
    double hi = 0;
    for (double v : values)
      if (std::isfinite(v)) hi = std::max(hi, v);
    s.hi = hi > 0 ? hi : 1.0;
  }
  // Round steps of 1, 2 or 5 times a power of ten, four or five of them up to hi; the top label
  // is hi itself (the printed maximum), so a round tick too close below it is left out.
  const double raw = (s.hi - s.lo) / 4;
  const double power = std::pow(10.0, std::floor(std::log10(raw)));
  double step = power;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * power <= raw * 1.25) step = m * power;
  s.ticks.push_back(s.lo);
  for (int k = 1; s.lo + k * step < s.hi - 0.4 * step; ++k) s.ticks.push_back(s.lo + k * step);
  s.ticks.push_back(s.hi);
  return s;
}

std::array<std::uint8_t, 3> heat_colour(double value, const ColourScale& scale) {
  const double span = scale.hi - scale.lo;
  double t = span > 0 ? (value - scale.lo) / span : 0;
  if (!(t > 0)) t = 0;  // also NaN
  if (t > 1) t = 1;
  return turbo()[static_cast<std::size_t>(std::lround(255.0 * t))];
}

VertexColours heat_colours(const std::vector<double>& values, const ColourScale& scale) {
  VertexColours c(static_cast<Eigen::Index>(values.size()), 3);
  for (std::size_t i = 0; i < values.size(); ++i) {
    const auto rgb = heat_colour(values[i], scale);
    for (int k = 0; k < 3; ++k)
      c(static_cast<Eigen::Index>(i), k) = rgb[static_cast<std::size_t>(k)];
  }
  return c;
}

ColourScale write_mesh_heatmap(const std::string& path, const ReliefMesh& mesh,
                               const std::vector<double>& per_vertex,
                               const HeatmapOptions& options) {
  check_path(path);
  ColourScale scale;
  detail::write_file_atomically(
      path, [&](std::ostream& out) { scale = write_mesh_heatmap(out, mesh, per_vertex, options); });
  return scale;
}

ColourScale write_pixel_heatmap(const std::string& path, int width, int height,
                                const std::vector<float>& values, const HeatmapOptions& options) {
  check_path(path);
  ColourScale scale;
  detail::write_file_atomically(path, [&](std::ostream& out) {
    scale = write_pixel_heatmap(out, width, height, values, options);
  });
  return scale;
}

ColourScale write_mesh_heatmap(std::ostream& out, const ReliefMesh& mesh,
                               const std::vector<double>& per_vertex,
                               const HeatmapOptions& options) {
  check_size(options);
  if (mesh.triangles.rows() == 0) throw InvalidInputError("cannot draw an empty mesh");
  if (per_vertex.size() != static_cast<std::size_t>(mesh.vertices.rows()))
    throw InvalidInputError("a mesh heat map needs one value per vertex");
  if (!mesh.vertices.allFinite()) throw InvalidInputError("the mesh has a non-finite coordinate");
  const ColourScale scale = colour_scale(per_vertex, options.max_value);

  detail::opencv_ops("draw the heat map").write_mesh_heatmap(out, mesh, per_vertex, scale, options);
  return scale;
}

ColourScale write_pixel_heatmap(std::ostream& out, int width, int height,
                                const std::vector<float>& values, const HeatmapOptions& options) {
  check_size(options);
  if (width <= 0 || height <= 0 ||
      values.size() != static_cast<std::size_t>(width) * static_cast<std::size_t>(height))
    throw InvalidInputError("a pixel heat map needs width * height values");
  const std::vector<double> as_double(values.begin(), values.end());
  const ColourScale scale = colour_scale(as_double, options.max_value);
  detail::opencv_ops("draw the heat map")
      .write_pixel_heatmap(out, width, height, values, scale, options);
  return scale;
}

}  // namespace basrelief
