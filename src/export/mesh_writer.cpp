#include <Eigen/Geometry>
#include <algorithm>
#include <bit>
#include <charconv>
#include <cstdint>
#include <cstring>
#include <ostream>

#include "basrelief/export.h"
#include "core/atomic_file.h"

namespace basrelief {

static_assert(std::endian::native == std::endian::little,
              "the STL and PLY writers assume a little-endian machine");

namespace {

// Buffered binary output: streams of millions of small writes are slow through ostream::write.
class ByteSink {
 public:
  explicit ByteSink(std::ostream& out) : out_(out) { buffer_.reserve(kSize); }
  ~ByteSink() { flush(); }
  template <class T>
  void put(const T& value) {
    const char* p = reinterpret_cast<const char*>(&value);
    buffer_.insert(buffer_.end(), p, p + sizeof(T));
    if (buffer_.size() >= kSize) flush();
  }
  void put_text(const char* s, std::size_t n) {
    buffer_.insert(buffer_.end(), s, s + n);
    if (buffer_.size() >= kSize) flush();
  }
  void flush() {
    out_.write(buffer_.data(), static_cast<std::streamsize>(buffer_.size()));
    written_ += buffer_.size();
    buffer_.clear();
  }
  [[nodiscard]] std::size_t written() const { return written_ + buffer_.size(); }

 private:
  static constexpr std::size_t kSize = 1 << 20;
  std::ostream& out_;
  std::vector<char> buffer_;
  std::size_t written_ = 0;
};

void write_stl(ByteSink& sink, const ReliefMesh& mesh) {
  char header[80] = {};
  std::strncpy(header, "binary STL written by basrelief", sizeof header - 1);
  sink.put_text(header, sizeof header);
  sink.put(static_cast<std::uint32_t>(mesh.triangles.rows()));
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.triangles(f, 0));
    const Eigen::Vector3d b = mesh.vertices.row(mesh.triangles(f, 1));
    const Eigen::Vector3d c = mesh.vertices.row(mesh.triangles(f, 2));
    Eigen::Vector3d n = (b - a).cross(c - a);
    const double len = n.norm();
    if (len > 0) n /= len;
    for (const Eigen::Vector3d& v : {n, a, b, c})
      for (int k = 0; k < 3; ++k) sink.put(static_cast<float>(v[k]));
    sink.put(std::uint16_t{0});
  }
}

void write_ply(ByteSink& sink, const ReliefMesh& mesh) {
  const std::string header =
      "ply\nformat binary_little_endian 1.0\ncomment written by basrelief\n"
      "element vertex " +
      std::to_string(mesh.vertices.rows()) +
      "\nproperty float x\nproperty float y\nproperty float z\n"
      "element face " +
      std::to_string(mesh.triangles.rows()) +
      "\nproperty list uchar int vertex_indices\nend_header\n";
  sink.put_text(header.data(), header.size());
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v)
    for (int k = 0; k < 3; ++k) sink.put(static_cast<float>(mesh.vertices(v, k)));
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    sink.put(std::uint8_t{3});
    for (int k = 0; k < 3; ++k) sink.put(static_cast<std::int32_t>(mesh.triangles(f, k)));
  }
}

void write_obj(ByteSink& sink, const ReliefMesh& mesh) {
  const char header[] = "# written by basrelief\n";
  sink.put_text(header, sizeof header - 1);
  char line[128];
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v) {
    // Shortest round-trip formatting: reading the file back gives the same doubles.
    char* p = line;
    *p++ = 'v';
    for (int k = 0; k < 3; ++k) {
      *p++ = ' ';
      p = std::to_chars(p, line + sizeof line, mesh.vertices(v, k)).ptr;
    }
    *p++ = '\n';
    sink.put_text(line, static_cast<std::size_t>(p - line));
  }
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    char* p = line;
    *p++ = 'f';
    for (int k = 0; k < 3; ++k) {
      *p++ = ' ';
      p = std::to_chars(p, line + sizeof line, mesh.triangles(f, k) + 1).ptr;
    }
    *p++ = '\n';
    sink.put_text(line, static_cast<std::size_t>(p - line));
  }
}

}  // namespace

MeshFormat mesh_format_of(const std::string& path) {
  const std::string ext = detail::lower_extension(path);
  if (ext == ".stl") return MeshFormat::Stl;
  if (ext == ".ply") return MeshFormat::Ply;
  if (ext == ".obj") return MeshFormat::Obj;
  throw InvalidInputError("cannot write '" + path +
                          "': unknown mesh extension (use .stl, .ply or .obj)");
}

bool is_mesh_extension(const std::string& path) {
  const std::string ext = detail::lower_extension(path);
  return ext == ".stl" || ext == ".ply" || ext == ".obj";
}

std::size_t write_mesh(std::ostream& out, const ReliefMesh& mesh, MeshFormat format) {
  // A bad index would read outside the vertices (STL) or write a file no reader takes.
  const auto nv = static_cast<int>(std::min<Eigen::Index>(mesh.vertices.rows(), INT32_MAX));
  if (mesh.triangles.size() > 0 &&
      (mesh.triangles.minCoeff() < 0 || mesh.triangles.maxCoeff() >= nv))
    throw InvalidInputError("the mesh has triangle indices outside its " + std::to_string(nv) +
                            " vertices");
  ByteSink sink(out);
  switch (format) {
    case MeshFormat::Stl:
      write_stl(sink, mesh);
      break;
    case MeshFormat::Ply:
      write_ply(sink, mesh);
      break;
    case MeshFormat::Obj:
      write_obj(sink, mesh);
      break;
  }
  sink.flush();
  if (!out) throw IOError("cannot write the mesh: the stream failed");
  return sink.written();
}

std::size_t write_mesh(const std::string& path, const ReliefMesh& mesh) {
  const MeshFormat format = mesh_format_of(path);
  std::size_t bytes = 0;
  detail::write_file_atomically(path,
                                [&](std::ostream& out) { bytes = write_mesh(out, mesh, format); });
  return bytes;
}

}  // namespace basrelief
