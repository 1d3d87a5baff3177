#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <assimp/Importer.hpp>
#include <filesystem>
#include <numeric>
#include <vector>

#include "basrelief/io.h"

namespace basrelief {

namespace {

std::string first_line(std::string s) {
  const auto nl = s.find_first_of("\r\n");
  if (nl != std::string::npos) s.resize(nl);
  return s;
}

}  // namespace

ReliefMesh read_mesh(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw IOError("cannot read '" + path + "': no such file");
  if (!std::filesystem::is_regular_file(path, ec))
    throw IOError("cannot read '" + path + "': not a file");
  Assimp::Importer importer;
  // Vertices are welded below by position: Assimp's own joining also compares the per-face
  // normals STL files carry, and so would leave every STL triangle separate.
  const aiScene* scene = importer.ReadFile(
      path, aiProcess_Triangulate | aiProcess_PreTransformVertices | aiProcess_SortByPType);
  if (!scene || !scene->mRootNode)
    throw IOError("cannot read '" + path + "': " + first_line(importer.GetErrorString()));

  std::vector<Eigen::Vector3d> positions;
  std::vector<Eigen::Vector3i> faces;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[m];
    if (!(mesh->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
    const int offset = static_cast<int>(positions.size());
    for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
      const aiVector3D& p = mesh->mVertices[v];
      positions.emplace_back(p.x, p.y, p.z);
      if (!positions.back().allFinite())
        throw InvalidInputError("'" + path + "' has NaN or infinite vertex coordinates");
    }
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices != 3) continue;
      faces.emplace_back(offset + static_cast<int>(face.mIndices[0]),
                         offset + static_cast<int>(face.mIndices[1]),
                         offset + static_cast<int>(face.mIndices[2]));
    }
  }
  if (faces.empty()) throw InvalidInputError("'" + path + "' has no triangles");

  // Weld vertices with identical positions.
  std::vector<int> order(positions.size());
  std::iota(order.begin(), order.end(), 0);
  auto less = [&](int a, int b) {
    const auto &p = positions[a], &q = positions[b];
    return std::lexicographical_compare(p.data(), p.data() + 3, q.data(), q.data() + 3);
  };
  std::sort(order.begin(), order.end(), less);
  std::vector<int> remap(positions.size());
  ReliefMesh out;
  std::vector<Eigen::Vector3d> unique;
  for (std::size_t k = 0; k < order.size(); ++k) {
    if (k == 0 || positions[order[k]] != positions[order[k - 1]])
      unique.push_back(positions[order[k]]);
    remap[order[k]] = static_cast<int>(unique.size()) - 1;
  }
  out.vertices.resize(static_cast<Eigen::Index>(unique.size()), 3);
  for (std::size_t v = 0; v < unique.size(); ++v)
    out.vertices.row(static_cast<Eigen::Index>(v)) = unique[v].transpose();
  out.triangles.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (std::size_t f = 0; f < faces.size(); ++f)
    for (int k = 0; k < 3; ++k) out.triangles(static_cast<Eigen::Index>(f), k) = remap[faces[f][k]];
  return out;
}

}  // namespace basrelief
