// Loads a case's meshes through Assimp, so whatever a dental CAD package exports (PLY,
// STL, OBJ, ...) works, and flattens the file's node tree into one triangle list.
#include <assimp/config.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/Importer.hpp>

#include <cmath>
#include <fstream>
#include <sstream>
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

// Assimp 5.2's PLY reader spins for ever on a header line it does not know, so a PLY
// header is checked here first: "ply", a format line, only the header keywords of the
// PLY specification, and an end_header within the first 64 KiB.
void check_ply_header(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) return;  // Assimp reports a file it cannot open
  std::string head(64 * 1024, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(in.gcount()));
  const bool named_ply = file.extension() == ".ply" || file.extension() == ".PLY";
  if (head.rfind("ply", 0) != 0) {
    if (named_ply)
      throw Error("mesh " + file.string() + ": not a PLY file (it does not start with \"ply\")");
    return;
  }
  std::istringstream lines(head);
  std::string line;
  std::getline(lines, line);  // "ply"
  bool has_format = false;
  for (int number = 2; std::getline(lines, line); ++number) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (keyword == "end_header") {
      if (!has_format) throw Error("mesh " + file.string() + ": PLY header has no format line");
      return;
    }
    if (keyword == "format") {
      std::string kind;
      words >> kind;
      if (kind != "ascii" && kind != "binary_little_endian" && kind != "binary_big_endian") {
        throw Error("mesh " + file.string() + ":" + std::to_string(number) +
                    ": PLY format must be ascii, binary_little_endian or binary_big_endian");
      }
      has_format = true;
    } else if (keyword != "comment" && keyword != "obj_info" && keyword != "element" &&
               keyword != "property") {
      throw Error("mesh " + file.string() + ":" + std::to_string(number) +
                  ": not a PLY header line (expected format, comment, element, property or "
                  "end_header): \"" +
                  line.substr(0, 60) + "\"");
    }
  }
  throw Error("mesh " + file.string() + ": PLY header has no end_header in its first 64 KiB");
}

}  // namespace

Mesh load_mesh(const std::filesystem::path& file) {
  const std::string name = file.string();
  check_ply_header(file);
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
