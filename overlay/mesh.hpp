#pragma once
// Triangle meshes of a case, in millimetres, loaded through Assimp (PLY, OBJ, STL and
// the other formats dental CAD software exports).
#include <cstdint>
#include <filesystem>
#include <vector>

#include <Eigen/Core>

namespace ostd::overlay {

struct Mesh {
  std::vector<Eigen::Vector3f> positions;  // millimetres
  std::vector<Eigen::Vector3f> normals;    // unit, one per position
  std::vector<uint32_t> indices;           // three per triangle
};

// Throws ostd::Error naming the file when it is missing, unreadable, or has no triangles.
Mesh load_mesh(const std::filesystem::path& file);

}  // namespace ostd::overlay
