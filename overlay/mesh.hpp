#pragma once
// Triangle meshes of a case, in millimetres, loaded through Assimp from the formats
// dental CAD software exports: PLY, STL and OBJ.
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "overlay/mesh_check.hpp"

namespace ostd::overlay {

struct Mesh {
  std::vector<Eigen::Vector3f> positions;  // millimetres
  std::vector<Eigen::Vector3f> normals;    // unit, one per position
  std::vector<uint32_t> indices;           // three per triangle
};

// A dental model's mesh is a few MiB (a whole-arch scan as binary STL some tens); this
// cap keeps a wrong file from being read whole, and what Assimp builds of it in memory
// (several times its size) within what the box has.
inline constexpr std::uintmax_t kMaxMeshBytes = 128 * 1024 * 1024;

// A .ply, .stl or .obj file (by its name's extension): read if it is a regular file of at
// most kMaxMeshBytes, checked (mesh_check.hpp), then read by Assimp. Throws ostd::Error
// naming the file ("mesh FILE: why", "mesh FILE:LINE: why") when it is missing,
// unreadable, inconsistent or has no triangles.
Mesh load_mesh(const std::filesystem::path& file);

// The same for a file's bytes already in memory; `name` is used in messages.
Mesh load_mesh_from_memory(std::string_view bytes, MeshFormat format, const std::string& name);

}  // namespace ostd::overlay
