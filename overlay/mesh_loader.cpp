// Loads a case's meshes through Assimp, so what dental CAD packages export (PLY, STL,
// OBJ) works, and flattens the file's node tree into one triangle list. The bytes are
// read within a size cap and checked first (mesh_check.hpp); Assimp gets them from
// memory, so what was checked is what it reads.
#include <assimp/config.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/Importer.hpp>

#include <cmath>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "daemon/common/bounded_file.hpp"
#include "daemon/common/error.hpp"
#include "overlay/mesh.hpp"
#include "overlay/mesh_check.hpp"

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

// What Assimp's import step made, checked before its post-processing runs on it: the
// bytes were checked already (mesh_check.hpp), so this guards against a reader of
// Assimp's that makes of them something else than they say.
void check_scene(const aiScene& scene, const std::string& name) {
  const auto fail = [&](const std::string& why) {
    throw Error("mesh " + name + ": Assimp's reading of it is inconsistent: " + why);
  };
  if (scene.mNumMeshes > 0 && scene.mMeshes == nullptr) fail("meshes missing");
  for (unsigned m = 0; m < scene.mNumMeshes; ++m) {
    const aiMesh* mesh = scene.mMeshes[m];
    if (mesh == nullptr || (mesh->mNumVertices > 0 && mesh->mVertices == nullptr) ||
        (mesh->mNumFaces > 0 && mesh->mFaces == nullptr)) {
      fail("mesh " + std::to_string(m) + " without its arrays");
    }
    for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
      const aiVector3D& p = mesh->mVertices[v];
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) {
        fail("a vertex that is not finite");
      }
    }
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices == 0 || face.mIndices == nullptr) fail("an empty face");
      for (unsigned i = 0; i < face.mNumIndices; ++i) {
        if (face.mIndices[i] >= mesh->mNumVertices) fail("a face index past the vertices");
      }
    }
  }
  // The node tree, without recursion: every node's meshes exist, and it is not deep.
  constexpr int kMaxDepth = 64;
  std::vector<std::pair<const aiNode*, int>> stack = {{scene.mRootNode, 0}};
  while (!stack.empty()) {
    const auto [node, depth] = stack.back();
    stack.pop_back();
    if (depth > kMaxDepth) fail("a node tree deeper than " + std::to_string(kMaxDepth));
    for (unsigned m = 0; m < node->mNumMeshes; ++m) {
      if (node->mMeshes[m] >= scene.mNumMeshes) fail("a node naming a mesh that is not there");
    }
    for (unsigned c = 0; c < node->mNumChildren; ++c) {
      if (node->mChildren[c] == nullptr) fail("a missing node");
      stack.emplace_back(node->mChildren[c], depth + 1);
    }
  }
}

const char* assimp_hint(MeshFormat format) {
  switch (format) {
    case MeshFormat::kPly:
      return "ply";
    case MeshFormat::kStl:
      return "stl";
    case MeshFormat::kObj:
      return "obj";
  }
  return "";
}

}  // namespace

Mesh load_mesh(const std::filesystem::path& file) {
  const std::string name = file.string();
  const std::optional<MeshFormat> format = mesh_format_of(file.filename().string());
  if (!format) {
    throw Error("mesh " + name + ": not a mesh format ostd reads (expected a " +
                std::string(kMeshFormats) + " file)");
  }
  std::string problem;
  const std::optional<std::string> bytes =
      try_read_bounded_file(file, "mesh", kMaxMeshBytes, problem);
  if (!bytes) throw Error("mesh " + name + ": " + problem);
  return load_mesh_from_memory(*bytes, *format, name);
}

Mesh load_mesh_from_memory(std::string_view bytes, MeshFormat format, const std::string& name) {
  check_mesh_bytes(bytes, format, name);
  const std::string obj = format == MeshFormat::kObj ? without_obj_material_libraries(bytes) : "";
  const std::string_view data = format == MeshFormat::kObj ? std::string_view(obj) : bytes;

  Assimp::Importer importer;
  // Drop points and lines: a surface renderer cannot draw them, and a file holding only
  // those then counts as having no triangles.
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE,
                              aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  // Imported without post-processing first, so that check_scene sees what the reader
  // made before any step of Assimp's works on it.
  const aiScene* scene =
      importer.ReadFileFromMemory(data.data(), data.size(), 0, assimp_hint(format));
  if (scene == nullptr || scene->mRootNode == nullptr) {
    throw Error("mesh " + name + ": Assimp cannot read it: " + importer.GetErrorString());
  }
  check_scene(*scene, name);
  scene = importer.ApplyPostProcessing(aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                                       aiProcess_GenSmoothNormals | aiProcess_SortByPType);
  if (scene == nullptr || scene->mRootNode == nullptr) {
    throw Error("mesh " + name + ": Assimp cannot process it: " + importer.GetErrorString());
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
