// load_mesh: the example meshes load as triangles with unit normals, and every way a mesh
// file can be bad ends in an ostd::Error that names the file.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <unistd.h>
#include <filesystem>
#include <fstream>
#include <string>

#include "daemon/common/error.hpp"
#include "overlay/mesh.hpp"
#include "tests/overlay/overlay_test_support.hpp"

namespace ostd::overlay {
namespace {

namespace fs = std::filesystem;

class MeshFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("ostd_mesh_test_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path write(const std::string& name, const std::string& text) const {
    fs::path file = dir_ / name;
    std::ofstream(file, std::ios::binary) << text;
    return file;
  }

  // The error load_mesh throws for `file`; fails the test if it throws none.
  static std::string error_for(const fs::path& file) {
    try {
      load_mesh(file);
    } catch (const Error& e) {
      return e.what();
    }
    ADD_FAILURE() << "load_mesh(" << file << ") did not throw";
    return {};
  }

  fs::path dir_;
};

const char* const kExampleMeshes[] = {"jaw.ply", "nerve_canal.ply", "implant.ply",
                                      "surgical_guide.ply"};

TEST(MeshLoader, ExampleMeshesHaveTrianglesAndUnitNormals) {
  for (const char* name : kExampleMeshes) {
    SCOPED_TRACE(name);
    const Mesh mesh = load_mesh(test::example_case_dir() / name);
    ASSERT_GT(mesh.indices.size(), 300u);
    EXPECT_EQ(mesh.indices.size() % 3, 0u);
    ASSERT_EQ(mesh.normals.size(), mesh.positions.size());
    for (const uint32_t index : mesh.indices) ASSERT_LT(index, mesh.positions.size());
    for (const auto& n : mesh.normals) ASSERT_NEAR(n.norm(), 1.0f, 1e-4f);
  }
}

// Each example mesh is made of closed surfaces whose faces point outward, so its signed
// volume is positive and about what its measurements say. A mesh turned inside out, or
// with a missing cap, fails this.
TEST(MeshLoader, ExampleMeshesAreClosedAndFaceOutward) {
  struct Expected {
    const char* name;
    double low_mm3, high_mm3;
  };
  // jaw: ~90 mm of arch × ~11 × ~23 mm section; implant: π·2²·10 less threads and apex;
  // canal: π·1.25²·~25 mm; guide: plate + skirts + sleeve.
  const Expected expected[] = {{"jaw.ply", 12000, 30000},
                               {"nerve_canal.ply", 80, 200},
                               {"implant.ply", 70, 126},
                               {"surgical_guide.ply", 2500, 8000}};
  for (const auto& e : expected) {
    SCOPED_TRACE(e.name);
    const Mesh mesh = load_mesh(test::example_case_dir() / e.name);
    double volume = 0;
    for (size_t i = 0; i < mesh.indices.size(); i += 3) {
      const Eigen::Vector3d a = mesh.positions[mesh.indices[i]].cast<double>();
      const Eigen::Vector3d b = mesh.positions[mesh.indices[i + 1]].cast<double>();
      const Eigen::Vector3d c = mesh.positions[mesh.indices[i + 2]].cast<double>();
      volume += a.dot(b.cross(c)) / 6.0;
    }
    EXPECT_GT(volume, e.low_mm3);
    EXPECT_LT(volume, e.high_mm3);
  }
}

TEST_F(MeshFiles, TriangulatesPolygonsAndJoinsSharedVertices) {
  // One quad, written with its own normal: two triangles over four shared vertices.
  const fs::path file = write("quad.ply",
                              "ply\nformat ascii 1.0\nelement vertex 4\n"
                              "property float x\nproperty float y\nproperty float z\n"
                              "element face 1\nproperty list uchar int vertex_indices\n"
                              "end_header\n0 0 0\n2 0 0\n2 3 0\n0 3 0\n4 0 1 2 3\n");
  const Mesh mesh = load_mesh(file);
  EXPECT_EQ(mesh.positions.size(), 4u);
  EXPECT_EQ(mesh.indices.size(), 6u);
  for (const auto& n : mesh.normals) EXPECT_NEAR(std::abs(n.z()), 1.0f, 1e-6f);
  EXPECT_FLOAT_EQ(
      mesh.positions[2].y() + mesh.positions[0].y() + mesh.positions[1].y() + mesh.positions[3].y(),
      6.0f);
}

TEST_F(MeshFiles, MissingFileIsAnErrorNamingIt) {
  const fs::path file = dir_ / "no_such_mesh.ply";
  const std::string message = error_for(file);
  EXPECT_NE(message.find(file.string()), std::string::npos) << message;
  EXPECT_NE(message.find("no such file"), std::string::npos) << message;
}

TEST_F(MeshFiles, GarbageFileIsAnErrorNamingIt) {
  const fs::path file = write("garbage.ply", "this is not a mesh\n\x01\x02\x03 at all\n");
  const std::string message = error_for(file);
  EXPECT_NE(message.find(file.string()), std::string::npos) << message;
  EXPECT_NE(message.find("not a PLY file"), std::string::npos) << message;
}

TEST_F(MeshFiles, GarbageOfAnotherFormatIsAnAssimpErrorNamingIt) {
  const fs::path file = write("garbage.obj", "\x01\x02\x03 not a mesh\n");
  const std::string message = error_for(file);
  EXPECT_NE(message.find(file.string()), std::string::npos) << message;
}

// Assimp 5.2 loops for ever on such a header; the loader must refuse it instead.
TEST_F(MeshFiles, PlyHeaderWithAnUnknownLineIsRefusedAtThatLine) {
  const fs::path file = write("bad_header.ply", "ply\nformat ascii 1.0\nthis is not a mesh\n");
  const std::string message = error_for(file);
  EXPECT_NE(message.find(file.string() + ":3: not a PLY header line"), std::string::npos)
      << message;
}

TEST_F(MeshFiles, PlyHeaderWithoutEndIsRefused) {
  const fs::path file = write("no_end.ply", "ply\nformat ascii 1.0\nelement vertex 3\n");
  const std::string message = error_for(file);
  EXPECT_NE(message.find("no end_header"), std::string::npos) << message;
}

TEST_F(MeshFiles, FileWithoutFacesIsAnErrorNamingIt) {
  // A valid PLY point cloud: vertices and an empty face list.
  const fs::path file = write("points.ply",
                              "ply\nformat ascii 1.0\nelement vertex 3\n"
                              "property float x\nproperty float y\nproperty float z\n"
                              "element face 0\nproperty list uchar int vertex_indices\n"
                              "end_header\n0 0 0\n1 0 0\n0 1 0\n");
  const std::string message = error_for(file);
  EXPECT_NE(message.find(file.string()), std::string::npos) << message;
}

TEST_F(MeshFiles, EmptyFileIsAnErrorNamingIt) {
  const fs::path file = write("empty.stl", "");
  const std::string message = error_for(file);
  EXPECT_NE(message.find(file.string()), std::string::npos) << message;
}

}  // namespace
}  // namespace ostd::overlay
