// A PLY mesh with vertex colours (MeshLab's way to show a per-vertex error).
#include <bit>
#include <ostream>

#include "basrelief/heatmap.h"
#include "core/atomic_file.h"

namespace basrelief {

static_assert(std::endian::native == std::endian::little,
              "the PLY writer assumes a little-endian machine");

std::size_t write_colored_ply(std::ostream& out, const ReliefMesh& mesh,
                              const VertexColours& colours) {
  if (colours.rows() != mesh.vertices.rows())
    throw InvalidInputError("a coloured mesh needs one colour per vertex (" +
                            std::to_string(mesh.vertices.rows()) + " vertices, " +
                            std::to_string(colours.rows()) + " colours)");
  const std::string header =
      "ply\nformat binary_little_endian 1.0\ncomment written by basrelief\n"
      "element vertex " +
      std::to_string(mesh.vertices.rows()) +
      "\nproperty float x\nproperty float y\nproperty float z\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      "element face " +
      std::to_string(mesh.triangles.rows()) +
      "\nproperty list uchar int vertex_indices\nend_header\n";
  // One buffer: 15 bytes a vertex and 13 a face.
  std::string body;
  body.reserve(header.size() + static_cast<std::size_t>(mesh.vertices.rows()) * 15 +
               static_cast<std::size_t>(mesh.triangles.rows()) * 13);
  body += header;
  auto put = [&body](const auto& value) {
    body.append(reinterpret_cast<const char*>(&value), sizeof value);
  };
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v) {
    for (int k = 0; k < 3; ++k) put(static_cast<float>(mesh.vertices(v, k)));
    for (int k = 0; k < 3; ++k) put(colours(v, k));
  }
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    put(std::uint8_t{3});
    for (int k = 0; k < 3; ++k) put(static_cast<std::int32_t>(mesh.triangles(f, k)));
  }
  out.write(body.data(), static_cast<std::streamsize>(body.size()));
  if (!out) throw IOError("cannot write the coloured mesh: the stream failed");
  return body.size();
}

std::size_t write_colored_ply(const std::string& path, const ReliefMesh& mesh,
                              const VertexColours& colours) {
  if (detail::lower_extension(path) != ".ply")
    throw InvalidInputError("cannot write '" + path + "': a coloured mesh is written as .ply");
  std::size_t bytes = 0;
  detail::write_file_atomically(
      path, [&](std::ostream& out) { bytes = write_colored_ply(out, mesh, colours); });
  return bytes;
}

}  // namespace basrelief
