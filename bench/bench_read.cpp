// Mesh reading benchmark (issue 9): read_mesh (basrelief's own PLY/STL/OFF/OBJ parsers) against
// what read_mesh was before them (Assimp's reader and the same weld by position), on the shared
// models as given (OBJ, OFF, GLB) and written as binary and ASCII PLY and STL. In-process, medians
// of N runs, files read once first so both find them in the page cache.
//
//   bench_read [--repeats N]
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <assimp/Importer.hpp>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <string>
#include <vector>

#include "basrelief/export.h"
#include "basrelief/io.h"
#include "bench_util.h"

namespace br = basrelief;
namespace fs = std::filesystem;

namespace {

template <class F>
double median_seconds(int repeats, F&& f) {
  std::vector<double> t;
  for (int i = 0; i < repeats; ++i) {
    const auto start = std::chrono::steady_clock::now();
    f();
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  return bench::median(t);
}

// read_mesh as it was before basrelief had its own parsers (commit 0c4c054).
br::ReliefMesh assimp_read_mesh(const std::string& path) {
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(
      path, aiProcess_Triangulate | aiProcess_PreTransformVertices | aiProcess_SortByPType);
  if (!scene) throw br::IOError(importer.GetErrorString());
  std::vector<Eigen::Vector3d> positions;
  std::vector<Eigen::Vector3i> faces;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[m];
    if (!(mesh->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
    const int offset = static_cast<int>(positions.size());
    for (unsigned v = 0; v < mesh->mNumVertices; ++v)
      positions.emplace_back(mesh->mVertices[v].x, mesh->mVertices[v].y, mesh->mVertices[v].z);
    for (unsigned f = 0; f < mesh->mNumFaces; ++f)
      if (mesh->mFaces[f].mNumIndices == 3)
        faces.emplace_back(offset + static_cast<int>(mesh->mFaces[f].mIndices[0]),
                           offset + static_cast<int>(mesh->mFaces[f].mIndices[1]),
                           offset + static_cast<int>(mesh->mFaces[f].mIndices[2]));
  }
  std::vector<int> order(positions.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    const auto &p = positions[a], &q = positions[b];
    return std::lexicographical_compare(p.data(), p.data() + 3, q.data(), q.data() + 3);
  });
  std::vector<int> remap(positions.size());
  std::vector<Eigen::Vector3d> unique;
  for (std::size_t k = 0; k < order.size(); ++k) {
    if (k == 0 || positions[order[k]] != positions[order[k - 1]])
      unique.push_back(positions[order[k]]);
    remap[order[k]] = static_cast<int>(unique.size()) - 1;
  }
  br::ReliefMesh out;
  out.vertices.resize(static_cast<Eigen::Index>(unique.size()), 3);
  for (std::size_t v = 0; v < unique.size(); ++v)
    out.vertices.row(static_cast<Eigen::Index>(v)) = unique[v].transpose();
  out.triangles.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (std::size_t f = 0; f < faces.size(); ++f)
    for (int k = 0; k < 3; ++k) out.triangles(static_cast<Eigen::Index>(f), k) = remap[faces[f][k]];
  return out;
}

void write_ascii_ply(const std::string& path, const br::ReliefMesh& m) {
  std::ofstream out(path);
  out << "ply\nformat ascii 1.0\nelement vertex " << m.vertices.rows()
      << "\nproperty float x\nproperty float y\nproperty float z\nelement face "
      << m.triangles.rows() << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (Eigen::Index v = 0; v < m.vertices.rows(); ++v)
    out << m.vertices(v, 0) << ' ' << m.vertices(v, 1) << ' ' << m.vertices(v, 2) << '\n';
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f)
    out << "3 " << m.triangles(f, 0) << ' ' << m.triangles(f, 1) << ' ' << m.triangles(f, 2)
        << '\n';
}

void write_ascii_stl(const std::string& path, const br::ReliefMesh& m) {
  std::ofstream out(path);
  out << "solid bench\n";
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f) {
    out << "facet normal 0 0 0\nouter loop\n";
    for (int k = 0; k < 3; ++k) {
      const auto p = m.vertices.row(m.triangles(f, k));
      out << "vertex " << p(0) << ' ' << p(1) << ' ' << p(2) << '\n';
    }
    out << "endloop\nendfacet\n";
  }
  out << "endsolid bench\n";
}

}  // namespace

int main(int argc, char** argv) {
  int repeats = 5;
  for (int i = 1; i < argc; ++i)
    if (!std::strcmp(argv[i], "--repeats") && i + 1 < argc) repeats = std::atoi(argv[++i]);
  const fs::path models = fs::path(BASRELIEF_DATA_DIR) / "models";
  if (!fs::exists(models)) {
    std::printf("bench_read: no shared models in %s\n", models.c_str());
    return 0;
  }
  const fs::path tmp = fs::temp_directory_path() / ("bench_read-" + std::to_string(::getpid()));
  fs::create_directories(tmp);
  std::vector<fs::path> names;
  for (const auto& e : fs::directory_iterator(models))
    if (e.path().extension() == ".obj" || e.path().extension() == ".off" ||
        e.path().extension() == ".glb")
      names.push_back(e.path());
  std::sort(names.begin(), names.end());

  std::printf("Mesh reading, median of %d runs, seconds: basrelief's parser / Assimp (as before)\n",
              repeats);
  std::printf("%-26s %9s | %-17s | %-17s | %-17s | %-17s | %-17s\n", "model", "triangles",
              "given (obj/off/glb)", "binary ply", "ascii ply", "binary stl", "ascii stl");
  double sum_ours = 0, sum_assimp = 0;
  for (const fs::path& model : names) {
    const br::ReliefMesh m = br::read_mesh(model.string());
    const std::string stem = (tmp / model.stem()).string();
    const std::vector<std::string> files = {model.string(), stem + ".ply", stem + "-ascii.ply",
                                            stem + ".stl", stem + "-ascii.stl"};
    br::write_mesh(files[1], m);
    write_ascii_ply(files[2], m);
    br::write_mesh(files[3], m);
    write_ascii_stl(files[4], m);
    std::printf("%-26s %9ld", model.filename().c_str(), static_cast<long>(m.triangles.rows()));
    for (const std::string& f : files) {
      br::read_mesh(f);  // into the page cache
      const double ours = median_seconds(repeats, [&] { br::read_mesh(f); });
      const double assimp = median_seconds(repeats, [&] { assimp_read_mesh(f); });
      sum_ours += ours;
      sum_assimp += assimp;
      std::printf(" | %7.4f / %7.4f", ours, assimp);
    }
    std::printf("\n");
  }
  std::printf("total: %.3f s with basrelief's parsers, %.3f s with Assimp (%.1fx)\n", sum_ours,
              sum_assimp, sum_assimp / sum_ours);
  fs::remove_all(tmp);
  return 0;
}
