#include <dlfcn.h>
#include <lib3mf/Model/COM/NMR_DLLInterfaces.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <bit>
#include <charconv>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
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
  // No flush on destruction: the writer flushes when it is done, and a stream that throws would
  // end the process from a destructor run while an exception unwinds.
  explicit ByteSink(std::ostream& out) : out_(out) { buffer_.reserve(kSize); }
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
  // Large blocks go to the stream as they are, after what is buffered: copying the STL writer's
  // 0.8 MB chunks through the buffer was a second pass over the file (89 MB at 1024 px).
  void put_block(const char* s, std::size_t n) {
    if (n < kSize / 2) return put_text(s, n);
    flush();
    out_.write(s, static_cast<std::streamsize>(n));
    written_ += n;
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

// One 50-byte STL record per triangle. Chunks of records are formatted in parallel into buffers of
// their own and written in order, a round of chunks at a time, while the next round is formatted:
// the write (the kernel's copy into the page cache, 0.5-2 s of a 4096 px full-resolution run's
// 1.4 GB on our VM) then hides the formatting instead of waiting for it. The same bytes for any
// number of threads, and never more than two rounds' buffers (13 MB) besides the mesh.
void write_stl(ByteSink& sink, const ReliefMesh& mesh) {
  char header[80] = {};
  std::strncpy(header, "binary STL written by basrelief", sizeof header - 1);
  sink.put_text(header, sizeof header);
  const Eigen::Index nf = mesh.triangles.rows();
  sink.put(static_cast<std::uint32_t>(nf));
  constexpr std::size_t kRecord = 50;
  constexpr Eigen::Index kChunk = Eigen::Index{1} << 14;  // 0.8 MB of records
  constexpr Eigen::Index kRound = 8;
  const Eigen::Index chunks = (nf + kChunk - 1) / kChunk;
  std::vector<std::vector<char>> buffers(2 * kRound);
  auto format = [&](Eigen::Index chunk, std::vector<char>& buffer) {
    const Eigen::Index begin = chunk * kChunk, end = std::min(nf, begin + kChunk);
    buffer.resize(static_cast<std::size_t>(end - begin) * kRecord);
    char* out = buffer.data();
    for (Eigen::Index f = begin; f < end; ++f) {
      const Eigen::Vector3d a = mesh.vertices.row(mesh.triangles(f, 0));
      const Eigen::Vector3d b = mesh.vertices.row(mesh.triangles(f, 1));
      const Eigen::Vector3d c = mesh.vertices.row(mesh.triangles(f, 2));
      Eigen::Vector3d n = (b - a).cross(c - a);
      const double len = n.norm();
      if (len > 0) n /= len;
      for (const Eigen::Vector3d& v : {n, a, b, c})
        for (int k = 0; k < 3; ++k) {
          const auto value = static_cast<float>(v[k]);
          std::memcpy(out, &value, sizeof value);
          out += sizeof value;
        }
      const std::uint16_t attributes = 0;
      std::memcpy(out, &attributes, sizeof attributes);
      out += sizeof attributes;
    }
  };
  // Rounds of kRound chunks in two sets of buffers: thread 0 writes round r while the others
  // format round r + 1 (thread 0 joins them when its write is done).
  const Eigen::Index rounds = (chunks + kRound - 1) / kRound;
  auto round_chunks = [&](Eigen::Index round) { return std::min(kRound, chunks - round * kRound); };
  auto buffer_of = [&](Eigen::Index chunk) -> std::vector<char>& {
    return buffers[static_cast<std::size_t>(chunk % (2 * kRound))];
  };
  // A stream with exceptions turned on may throw from a write: carried out of the parallel region
  // (where it would end the process) and thrown after it.
  std::exception_ptr failure;
  for (Eigen::Index round = -1; round < rounds && !failure; ++round) {
    const Eigen::Index next = round + 1 < rounds ? round_chunks(round + 1) : 0;
#pragma omp parallel if (next > 1)
    {
#pragma omp master
      if (round >= 0) try {
          for (Eigen::Index c = round * kRound; c < round * kRound + round_chunks(round); ++c)
            sink.put_block(buffer_of(c).data(), buffer_of(c).size());
        } catch (...) {
          failure = std::current_exception();
        }
#pragma omp for schedule(dynamic, 1) nowait
      for (Eigen::Index c = (round + 1) * kRound; c < (round + 1) * kRound + next; ++c)
        format(c, buffer_of(c));
    }
  }
  if (failure) std::rethrow_exception(failure);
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

// A UUID (version 4 layout) from a 64-bit hash of the mesh and a salt: lib3mf would draw random
// ones, and the same relief must give the same bytes.
std::string mesh_uuid(std::uint64_t hash, std::uint64_t salt) {
  std::uint64_t a = hash ^ (salt * 0x9e3779b97f4a7c15ull), b = a * 0xff51afd7ed558ccdull + salt;
  a ^= a >> 33;
  b ^= b >> 29;
  char text[40];
  std::snprintf(text, sizeof text, "%08x-%04x-4%03x-%04x-%012llx", static_cast<unsigned>(a >> 32),
                static_cast<unsigned>((a >> 16) & 0xffff), static_cast<unsigned>(a & 0xfff),
                static_cast<unsigned>(0x8000 | ((b >> 48) & 0x3fff)),
                static_cast<unsigned long long>(b & 0xffffffffffffull));
  return text;
}

// lib3mf's functions, loaded with the first 3MF file rather than linked: lib3mf and what it
// needs (libzip, libcrypto, ...) cost every process that links them 3.6 ms of dynamic loading,
// a quarter of the command's start-up, and most runs write no 3MF. Its header gives the types.
struct Lib3mf {
// clang-format off
#define BASRELIEF_LIB3MF_FUNCTIONS(X)                                                   \
  X(createmodel) X(release) X(model_setunit) X(model_addmeshobject) X(object_setnameutf8) \
  X(meshobject_setgeometry) X(model_addbuilditem) X(object_setuuidutf8)                   \
  X(builditem_setuuidutf8) X(model_setbuilduuidutf8) X(model_querywriter)                 \
  X(writer_getstreamsize) X(writer_writetobuffer) X(writer_writetocallback)
// clang-format on
#define BASRELIEF_LIB3MF_POINTER(name) decltype(&NMR::lib3mf_##name) name = nullptr;
  BASRELIEF_LIB3MF_FUNCTIONS(BASRELIEF_LIB3MF_POINTER)
#undef BASRELIEF_LIB3MF_POINTER
};

Lib3mf load_lib3mf() {
  // Never closed: the functions stay valid for the process's life.
  void* library = ::dlopen(BASRELIEF_LIB3MF_SONAME, RTLD_NOW | RTLD_LOCAL);
  if (!library)
    throw IOError(std::string("cannot write the 3MF file: lib3mf is not installed (") +
                  ::dlerror() + ")");
  Lib3mf api;
#define BASRELIEF_LIB3MF_LOAD(name)                                                   \
  api.name = reinterpret_cast<decltype(api.name)>(::dlsym(library, "lib3mf_" #name)); \
  if (!api.name)                                                                      \
    throw IOError("cannot write the 3MF file: " BASRELIEF_LIB3MF_SONAME " lacks lib3mf_" #name);
  BASRELIEF_LIB3MF_FUNCTIONS(BASRELIEF_LIB3MF_LOAD)
#undef BASRELIEF_LIB3MF_LOAD
#undef BASRELIEF_LIB3MF_FUNCTIONS
  return api;
}

const Lib3mf& lib3mf() {
  static const Lib3mf api = load_lib3mf();  // a failed load throws and is tried again next time
  return api;
}

// Where lib3mf's export callbacks write the package: `out` from `start` on. Their signatures are
// lib3mf's (Common/Platform/NMR_ExportStream_Callback.h); 0 is success. A failure returned to
// lib3mf ends the process (its exception leaves through a destructor: tried), so they always
// succeed, stop writing once the stream has failed, and the stream is checked afterwards.
struct PackageSink {
  std::ostream& out;
  std::streampos start;
  std::uint64_t position = 0, size = 0;
};

std::uint32_t write_package_chunk(std::uint8_t* data, std::uint32_t bytes, void* user) {
  auto& sink = *static_cast<PackageSink*>(user);
  if (sink.out) sink.out.write(reinterpret_cast<const char*>(data), bytes);
  sink.position += bytes;
  sink.size = std::max(sink.size, sink.position);
  return 0;
}

std::uint32_t seek_package(std::uint64_t position, void* user) {
  auto& sink = *static_cast<PackageSink*>(user);
  if (sink.out) sink.out.seekp(sink.start + static_cast<std::streamoff>(position));
  sink.position = position;
  return 0;
}

// 3MF through lib3mf (the 3MF Consortium's reference implementation, from Debian): the package
// layout (content types, relationships, the model part) is what slicers check, and a library
// that writes it for a living gets it right. One mesh object, one build item, millimetres.
std::size_t write_3mf(std::ostream& out, const ReliefMesh& mesh) {
  using namespace NMR;
  const Lib3mf& api = lib3mf();
  auto check = [](LIB3MFRESULT result, const char* what) {
    if (result != LIB3MF_OK) throw IOError(std::string("cannot write the 3MF file: ") + what);
  };
  PLib3MFModel* model = nullptr;
  check(api.createmodel(&model), "no model");
  struct Release {
    decltype(Lib3mf::release) release;
    PLib3MFBase* p;
    ~Release() {
      if (p) release(p);
    }
  } release_model{api.release, model};
  check(api.model_setunit(model, MODELUNIT_MILLIMETER), "unit");
  PLib3MFModelMeshObject* object = nullptr;
  check(api.model_addmeshobject(model, &object), "mesh object");
  Release release_object{api.release, object};
  check(api.object_setnameutf8(object, "relief"), "name");
  std::vector<MODELMESHVERTEX> vertices(static_cast<std::size_t>(mesh.vertices.rows()));
#pragma omp parallel for schedule(static)
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v)
    for (int k = 0; k < 3; ++k)
      vertices[static_cast<std::size_t>(v)].m_fPosition[k] =
          static_cast<float>(mesh.vertices(v, k));
  std::vector<MODELMESHTRIANGLE> triangles(static_cast<std::size_t>(mesh.triangles.rows()));
#pragma omp parallel for schedule(static)
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      triangles[static_cast<std::size_t>(f)].m_nIndices[k] =
          static_cast<DWORD>(mesh.triangles(f, k));
  check(api.meshobject_setgeometry(object, vertices.data(), static_cast<DWORD>(vertices.size()),
                                   triangles.data(), static_cast<DWORD>(triangles.size())),
        "geometry");
  PLib3MFModelBuildItem* item = nullptr;
  check(api.model_addbuilditem(model, object, nullptr, &item), "build item");
  Release release_item{api.release, item};
  std::uint64_t hash = 1469598103934665603ull;  // FNV-1a over the geometry's bytes
  auto mix = [&hash](const void* data, std::size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < n; ++i) hash = (hash ^ p[i]) * 1099511628211ull;
  };
  mix(vertices.data(), vertices.size() * sizeof(MODELMESHVERTEX));
  mix(triangles.data(), triangles.size() * sizeof(MODELMESHTRIANGLE));
  check(api.object_setuuidutf8(object, mesh_uuid(hash, 1).c_str()), "object UUID");
  check(api.builditem_setuuidutf8(item, mesh_uuid(hash, 2).c_str()), "item UUID");
  check(api.model_setbuilduuidutf8(model, mesh_uuid(hash, 3).c_str()), "build UUID");
  PLib3MFModelWriter* writer = nullptr;
  check(api.model_querywriter(model, "3mf", &writer), "writer");
  Release release_writer{api.release, writer};
  // Streamed into `out` where it can seek (a file): the size query writes the whole package
  // once just to measure it, which doubled the time (1024 px full grid: 4.0 s).
  const std::streampos start = out.tellp();
  if (start != std::streampos(-1)) {
    PackageSink sink{out, start};
    check(api.writer_writetocallback(writer, reinterpret_cast<void*>(&write_package_chunk),
                                     reinterpret_cast<void*>(&seek_package), &sink),
          "package");
    out.seekp(start + static_cast<std::streamoff>(sink.size));
    return static_cast<std::size_t>(sink.size);
  }
  ULONG64 size = 0;  // a stream that cannot seek (a pipe): through a buffer
  check(api.writer_getstreamsize(writer, &size), "size");
  std::vector<BYTE> bytes(static_cast<std::size_t>(size));
  check(api.writer_writetobuffer(writer, bytes.data(), size), "package");
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
  return bytes.size();
}

}  // namespace

MeshFormat mesh_format_of(const std::string& path) {
  const std::string ext = detail::lower_extension(path);
  if (ext == ".stl") return MeshFormat::Stl;
  if (ext == ".ply") return MeshFormat::Ply;
  if (ext == ".obj") return MeshFormat::Obj;
  if (ext == ".3mf") return MeshFormat::ThreeMf;
  throw InvalidInputError("cannot write '" + path +
                          "': unknown mesh extension (use .stl, .3mf, .ply or .obj)");
}

bool is_millimetre_format(MeshFormat format) {
  return format == MeshFormat::Stl || format == MeshFormat::ThreeMf;
}

bool is_mesh_extension(const std::string& path) {
  const std::string ext = detail::lower_extension(path);
  return ext == ".stl" || ext == ".ply" || ext == ".obj" || ext == ".3mf";
}

std::size_t write_mesh(std::ostream& out, const ReliefMesh& mesh, MeshFormat format) {
  // A bad index would read outside the vertices (STL) or write a file no reader takes.
  const auto nv = static_cast<int>(std::min<Eigen::Index>(mesh.vertices.rows(), INT32_MAX));
  if (mesh.triangles.size() > 0 &&
      (mesh.triangles.minCoeff() < 0 || mesh.triangles.maxCoeff() >= nv))
    throw InvalidInputError("the mesh has triangle indices outside its " + std::to_string(nv) +
                            " vertices");
  if (format == MeshFormat::ThreeMf) {
    // lib3mf counts vertices and triangles in 32 bits.
    if (mesh.triangles.rows() > UINT32_MAX || mesh.vertices.rows() > UINT32_MAX)
      throw InvalidInputError("the mesh is too large for a 3MF file");
    const std::size_t bytes = write_3mf(out, mesh);
    if (!out) throw IOError("cannot write the mesh: the stream failed");
    return bytes;
  }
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
    case MeshFormat::ThreeMf:
      break;  // written above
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
