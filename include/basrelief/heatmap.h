#pragma once
/// \file heatmap.h
/// Showing an error on a relief: a colour scale, heat-map pictures with a colour bar and its
/// numbers (as in the paper's Fig. 7), and a mesh with vertex colours for MeshLab. As in
/// export.h, every writer takes a std::ostream or a path (written to a temporary file, renamed
/// when complete).

#include <array>
#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "basrelief/types.h"

namespace basrelief {

/// #V by 3 colours, red, green, blue in 0..255, one row per vertex.
using VertexColours = Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// The range a colour bar spans and the values it labels.
struct ColourScale {
  double lo = 0;  ///< Bottom of the bar (the lowest colour).
  double hi = 1;  ///< Top of the bar (the highest colour): the largest value unless fixed.
  /// Labelled values from lo to hi, both included: round numbers in between.
  std::vector<double> ticks;
};

/// The scale of a heat map of `values`: from 0 to their largest finite value, or to `max_value`
/// when it is > 0 (one scale for several pictures). NaN values are ignored. If every value is 0,
/// hi = 1 so that colours stay defined.
ColourScale colour_scale(const std::vector<double>& values, double max_value = 0);

/// The colour of `value` on `scale`: a blue-to-red map (OpenCV's Turbo), the lowest colour at
/// scale.lo and below, the highest at scale.hi and above. RGB.
std::array<std::uint8_t, 3> heat_colour(double value, const ColourScale& scale);

/// heat_colour of each value.
VertexColours heat_colours(const std::vector<double>& values, const ColourScale& scale);

/// What a heat-map picture shows besides the colours.
struct HeatmapOptions {
  int size = 1024;       ///< Pixels of the drawing's longest side (the colour bar is added beside).
  std::string title;     ///< Drawn above the picture (ASCII).
  std::string units;     ///< Unit of the values, written under the colour bar, e.g. "mm".
  double max_value = 0;  ///< Top of the scale; 0 = the largest value.
  /// Mesh pictures: the view, turned from straight above (+z) by these angles (degrees), e.g.
  /// azimuth -20, elevation -50 for the oblique view of the relief previews.
  double azimuth_deg = 0, elevation_deg = 0;
};

/// A mesh coloured by a value per vertex (interpolated across each triangle), shaded, seen along
/// -z (turned by options' angles), orthographic, with a colour bar and its scale, as a PNG.
/// Returns the scale used. \throw InvalidInputError for an empty mesh, values not one per vertex
/// or a size out of [16, 16384]; IOError if the stream fails.
ColourScale write_mesh_heatmap(std::ostream& out, const ReliefMesh& mesh,
                               const std::vector<double>& per_vertex,
                               const HeatmapOptions& options = {});

/// The same to a file. \throw as the stream form; InvalidInputError for a path not ending in
/// .png; IOError if it cannot be written.
ColourScale write_mesh_heatmap(const std::string& path, const ReliefMesh& mesh,
                               const std::vector<double>& per_vertex,
                               const HeatmapOptions& options = {});

/// A per-pixel field (width * height values, row-major from the top; NaN = not drawn, white)
/// coloured, scaled to options.size, with a colour bar and its scale, as a PNG. Returns the
/// scale. \throw InvalidInputError for values not width * height or a bad size; IOError if the
/// stream fails.
ColourScale write_pixel_heatmap(std::ostream& out, int width, int height,
                                const std::vector<float>& values,
                                const HeatmapOptions& options = {});

/// The same to a file. \throw as the stream form; InvalidInputError for a path not ending in .png.
ColourScale write_pixel_heatmap(const std::string& path, int width, int height,
                                const std::vector<float>& values,
                                const HeatmapOptions& options = {});

/// Writes a binary little-endian PLY with a colour per vertex (uchar red, green, blue), as
/// MeshLab reads it. Returns the bytes written.
/// \throw InvalidInputError for colours not one row per vertex; IOError if the stream fails.
std::size_t write_colored_ply(std::ostream& out, const ReliefMesh& mesh,
                              const VertexColours& colours);

/// The same to a file. \throw as the stream form; InvalidInputError for a path not ending in .ply;
/// IOError if it cannot be written.
std::size_t write_colored_ply(const std::string& path, const ReliefMesh& mesh,
                              const VertexColours& colours);

}  // namespace basrelief
