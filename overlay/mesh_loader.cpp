// Loads a case's meshes through Assimp, so whatever a dental CAD package exports (PLY,
// STL, OBJ, ...) works, and flattens the file's node tree into one triangle list.
#include <assimp/config.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/Importer.hpp>

#include <cmath>
#include <string>

#include <Eigen/Geometry>

#include "daemon/common/error.hpp"
#include "overlay/mesh.hpp"

namespace ostd::overlay {
namespace {

Eigen::Matrix4f to_eigen(const aiMatrix4x4& m) {
  Eigen::Matrix4f out;
  out << m.a1, m.a2, m.a3, m.a4, m.b1, m.b2, m.b3, m.b4, m.c1, m.c2, m.c3, m.c4, m.d1, m.d2, m.d3,
      m.d4;
  return out;
}

void append_node(const aiScene& scene, const aiNode& node, const Eigen::Matrix4f& parent,
                 Mesh& out) {
  const Eigen::Matrix4f transform = parent * to_eigen(node.mTransformation);
  const Eigen::Matrix3f normal_transform = transform.topLeftCorner<3, 3>().inverse().transpose();
  for (unsigned m = 0; m < node.mNumMeshes; ++m) {
    const aiMesh& mesh = *scene.mMeshes[node.mMeshes[m]];
    if ((mesh.mPrimitiveTypes & aiPrimitiveType_TRIANGLE) == 0) continue;
    const auto base = static_cast<uint32_t>(out.positions.size());
    for (unsigned v = 0; v < mesh.mNumVertices; ++v) {
      const aiVector3D& p = mesh.mVertices[v];
      out.positions.push_back((transform * Eigen::Vector4f(p.x, p.y, p.z, 1.0f)).head<3>());
      Eigen::Vector3f n = Eigen::Vector3f::Zero();
      if (mesh.mNormals != nullptr) {
        n = normal_transform *
            Eigen::Vector3f(mesh.mNormals[v].x, mesh.mNormals[v].y, mesh.mNormals[v].z);
      }
      out.normals.push_back(n);
    }
    for (unsigned f = 0; f < mesh.mNumFaces; ++f) {
      const aiFace& face = mesh.mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines left after triangulation
      for (unsigned i = 0; i < 3; ++i) out.indices.push_back(base + face.mIndices[i]);
    }
  }
  for (unsigned c = 0; c < node.mNumChildren; ++c) {
    append_node(scene, *node.mChildren[c], transform, out);
  }
}

// Assimp leaves NaN normals on vertices of degenerate faces (and none at all where it
// could not make them). Those get the area-weighted normal of their faces instead, and
// a vertex on nothing but degenerate faces gets an arbitrary unit normal: it covers no
// pixels, so its shading cannot be seen.
void make_normals_unit(Mesh& mesh) {
  std::vector<Eigen::Vector3f> from_faces(mesh.positions.size(), Eigen::Vector3f::Zero());
  for (size_t i = 0; i + 2 < mesh.indices.size(); i += 3) {
    const uint32_t a = mesh.indices[i], b = mesh.indices[i + 1], c = mesh.indices[i + 2];
    const Eigen::Vector3f area_normal =
        (mesh.positions[b] - mesh.positions[a]).cross(mesh.positions[c] - mesh.positions[a]);
    from_faces[a] += area_normal;
    from_faces[b] += area_normal;
    from_faces[c] += area_normal;
  }
  for (size_t v = 0; v < mesh.normals.size(); ++v) {
    Eigen::Vector3f& n = mesh.normals[v];
    if (!n.allFinite() || n.norm() < 1e-12f) n = from_faces[v];
    if (!n.allFinite() || n.norm() < 1e-12f) n = Eigen::Vector3f::UnitZ();
    n.normalize();
  }
}

}  // namespace

Mesh load_mesh(const std::filesystem::path& file) {
  const std::string name = file.string();
  Assimp::Importer importer;
  // Drop points and lines: a surface renderer cannot draw them, and a file holding only
  // those then counts as having no triangles.
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE,
                              aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  const aiScene* scene =
      importer.ReadFile(name, aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                                  aiProcess_GenSmoothNormals | aiProcess_SortByPType);
  if (scene == nullptr || scene->mRootNode == nullptr) {
    std::error_code error;
    const bool exists = std::filesystem::exists(file, error);
    throw Error("mesh " + name + (exists ? "" : " (no such file)") +
                ": Assimp cannot read it: " + importer.GetErrorString());
  }
  Mesh mesh;
  append_node(*scene, *scene->mRootNode, Eigen::Matrix4f::Identity(), mesh);
  if (mesh.indices.empty()) {
    const std::string assimp_message = importer.GetErrorString();
    throw Error("mesh " + name + ": has no triangles" +
                (assimp_message.empty() ? std::string() : " (Assimp: " + assimp_message + ")"));
  }
  make_normals_unit(mesh);
  return mesh;
}

}  // namespace ostd::overlay
