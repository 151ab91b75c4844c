// load_mesh: the example meshes load as triangles with unit normals, and every way a mesh
// file can be bad ends in an ostd::Error that names the file.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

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
  EXPECT_NE(message.find("cannot read mesh: No such file or directory"), std::string::npos)
      << message;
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

// ---- input hardening: every kind of damaged mesh that crashed, hung or slipped through ---

// A binary little-endian PLY of `vertices` (x y z floats) and faces, each a uchar count
// and int indices, as CAD tools write them.
std::string binary_ply(const std::vector<std::array<float, 3>>& vertices,
                       const std::vector<std::vector<int32_t>>& faces,
                       const std::string& face_list = "property list uchar int vertex_indices") {
  std::string out = "ply\nformat binary_little_endian 1.0\nelement vertex " +
                    std::to_string(vertices.size()) +
                    "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
                    std::to_string(faces.size()) + "\n" + face_list + "\nend_header\n";
  for (const auto& v : vertices) out.append(reinterpret_cast<const char*>(v.data()), 12);
  for (const auto& f : faces) {
    out += static_cast<char>(f.size());
    for (const int32_t i : f) out.append(reinterpret_cast<const char*>(&i), 4);
  }
  return out;
}

const std::vector<std::array<float, 3>> kTriangle = {{0, 0, 0}, {10, 0, 0}, {0, 10, 0}};

std::string ascii_ply(const std::string& vertex_lines, int vertices, const std::string& face_lines,
                      int faces) {
  return "ply\nformat ascii 1.0\nelement vertex " + std::to_string(vertices) +
         "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
         std::to_string(faces) + "\nproperty list uchar int vertex_indices\nend_header\n" +
         vertex_lines + face_lines;
}

TEST_F(MeshFiles, ABinaryPlyLoadsAndEveryCutOfItIsRefused) {
  const std::string good = binary_ply(kTriangle, {{0, 1, 2}});
  EXPECT_EQ(load_mesh(write("good.ply", good)).indices.size(), 3u);
  // Cut short by 3 bytes crashed Assimp; every cut inside the body is refused by name.
  const std::size_t header = good.find("end_header\n") + 11;
  for (std::size_t n = header; n < good.size(); ++n) {
    const std::string message = error_for(write("cut.ply", good.substr(0, n)));
    EXPECT_NE(message.find("cut short"), std::string::npos) << "cut at " << n << ": " << message;
  }
}

TEST_F(MeshFiles, AFaceIndexOutOfRangeIsRefused) {
  const fs::path binary = write("binary.ply", binary_ply(kTriangle, {{0, 1, 3}}));
  EXPECT_EQ(error_for(binary),
            "mesh " + binary.string() + ": face 0 has vertex index 3, not one of the 3 vertices");
  EXPECT_NE(error_for(write("negative.ply", binary_ply(kTriangle, {{0, -1, 2}})))
                .find("face 0 has vertex index -1"),
            std::string::npos);
  const fs::path ascii =
      write("ascii.ply", ascii_ply("0 0 0\n1 0 0\n0 1 0\n", 3, "3 0 1 2\n3 0 1 7\n", 2));
  EXPECT_EQ(error_for(ascii),
            "mesh " + ascii.string() + ":14: face 1 has vertex index 7, not one of the 3 vertices");
}

TEST_F(MeshFiles, AFaceOfFewerThanThreeIndicesIsRefused) {
  for (const std::vector<int32_t>& face :
       {std::vector<int32_t>{}, std::vector<int32_t>{0}, std::vector<int32_t>{0, 1}}) {
    const fs::path file = write("short.ply", binary_ply(kTriangle, {{0, 1, 2}, face}));
    EXPECT_EQ(error_for(file), "mesh " + file.string() + ": face 1 has " +
                                   std::to_string(face.size()) +
                                   " vertex indices (a face needs at least 3)");
  }
}

// A list count of 4 where the file holds three indices, and a 4-byte list count:
// Assimp read past the end of its buffer (SIGBUS).
TEST_F(MeshFiles, AListCountThatDoesNotFitTheFileIsRefused) {
  std::string four = binary_ply(kTriangle, {{0, 1, 2}});
  four[four.size() - 13] = 4;
  EXPECT_NE(error_for(write("four.ply", four)).find("cut short"), std::string::npos);
  std::string wide =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
      "property float y\nproperty float z\nelement face 1\n"
      "property list uint int vertex_indices\nend_header\n";
  for (const auto& v : kTriangle) wide.append(reinterpret_cast<const char*>(v.data()), 12);
  const uint32_t huge = 0xfffffff0u;
  wide.append(reinterpret_cast<const char*>(&huge), 4);
  EXPECT_NE(error_for(write("wide.ply", wide)).find("cut short"), std::string::npos);
}

// A 200-byte PLY declaring 10^8 vertices took 91 s and 6 GB before failing.
TEST_F(MeshFiles, CountsAreCheckedAgainstTheFileSizeBeforeAnythingIsRead) {
  const fs::path ascii = write("huge.ply", ascii_ply("0 0 0\n", 100000000, "3 0 0 0\n", 1));
  EXPECT_EQ(error_for(ascii),
            "mesh " + ascii.string() +
                ":3: PLY element \"vertex\" declares 100000000 records, more "
                "than the 14 bytes after the header can hold (cut short, or a wrong count)");
  std::string binary = binary_ply(kTriangle, {{0, 1, 2}});
  binary.replace(binary.find("vertex 3"), 8, "vertex 100000000");
  EXPECT_NE(error_for(write("huge_binary.ply", binary)).find("declares 100000000 records"),
            std::string::npos);
}

TEST_F(MeshFiles, NanInfiniteAndAbsurdCoordinatesAreRefusedInEveryFormat) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(
      error_for(write("nan.ply", binary_ply({{0, 0, 0}, {nan, 0, 0}, {0, 1, 0}}, {{0, 1, 2}}))),
      "mesh " + (dir_ / "nan.ply").string() +
          ": vertex 1 has a vertex coordinate of nan (coordinates must be finite)");
  EXPECT_NE(error_for(write("inf.ply", ascii_ply("0 0 0\n1 0 inf\n0 1 0\n", 3, "3 0 1 2\n", 1)))
                .find(":11: vertex 1 has a vertex coordinate of inf"),
            std::string::npos);
  EXPECT_NE(error_for(write("far.ply", ascii_ply("0 0 0\n1 0 2e6\n0 1 0\n", 3, "3 0 1 2\n", 1)))
                .find("a vertex coordinate of 2e+06 mm (at most 1e+06 mm: is the mesh in "
                      "millimetres?)"),
            std::string::npos);
  EXPECT_NE(error_for(write("nan.obj", "v 0 0 0\nv 1 0 0\nv 0 nan 0\nf 1 2 3\n"))
                .find(":3: v values must be finite"),
            std::string::npos);
  EXPECT_NE(error_for(write("nan.stl",
                            "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                            "vertex 0 -inf 0\nendloop\nendfacet\nendsolid x\n"))
                .find(":6: a vertex coordinate of -inf"),
            std::string::npos);
}

std::string binary_stl(const std::vector<std::array<float, 9>>& facets) {
  std::string out(80, ' ');
  const auto n = static_cast<uint32_t>(facets.size());
  out.append(reinterpret_cast<const char*>(&n), 4);
  for (const auto& f : facets) {
    const float normal[3] = {0, 0, 1};
    out.append(reinterpret_cast<const char*>(normal), 12);
    out.append(reinterpret_cast<const char*>(f.data()), 36);
    out.append(2, '\0');
  }
  return out;
}

TEST_F(MeshFiles, StlFilesLoadAndDamagedOnesAreRefused) {
  const std::array<float, 9> facet = {0, 0, 0, 10, 0, 0, 0, 10, 0};
  EXPECT_EQ(load_mesh(write("good.stl", binary_stl({facet, facet}))).indices.size(), 6u);
  const std::string ascii =
      "solid t\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n"
      "   vertex 0 1 0\n  endloop\n endfacet\nendsolid t\n";
  EXPECT_EQ(load_mesh(write("good_ascii.stl", ascii)).indices.size(), 3u);

  const fs::path cut = write("cut.stl", binary_stl({facet, facet}).substr(0, 84 + 50 + 20));
  EXPECT_EQ(error_for(cut), "mesh " + cut.string() +
                                ": not an STL file: a binary STL of 2 facets is 184 bytes, this "
                                "is 154 (cut short?), and it does not begin with \"solid\"");
  EXPECT_NE(error_for(write("none.stl", binary_stl({}))).find("has no triangles"),
            std::string::npos);
  std::string four = ascii;
  four.insert(four.find("  endloop"), "   vertex 1 1 0\n");
  EXPECT_NE(error_for(write("four.stl", four)).find(":7: a facet with more than 3 vertices"),
            std::string::npos);
  EXPECT_NE(error_for(write("open.stl", ascii.substr(0, ascii.find("endsolid")))).find("cut short"),
            std::string::npos);
}

TEST_F(MeshFiles, ObjFilesLoadAndDamagedOnesAreRefused) {
  const std::string good =
      "# a quad\nmtllib materials.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
      "vn 0 0 1\nvt 0 0\nf 1/1/1 2/1/1 3/1/1 -1/1/1\n";
  EXPECT_EQ(load_mesh(write("good.obj", good)).indices.size(), 6u);
  const fs::path far = write("far.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n");
  EXPECT_EQ(error_for(far),
            "mesh " + far.string() + ":4: vertex index 4 is not one of the 3 written before it");
  EXPECT_NE(error_for(write("zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"))
                .find("vertex index 0 is not one"),
            std::string::npos);
  EXPECT_NE(error_for(write("back.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -4 1 2\n"))
                .find("vertex index -4 is not one"),
            std::string::npos);
  EXPECT_NE(error_for(write("two.obj", "v 0 0 0\nv 1 0 0\nf 1 2\n"))
                .find(":3: a face with 2 vertices (at least 3)"),
            std::string::npos);
  EXPECT_NE(error_for(write("vt.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/2 2/1 3/1\n"))
                .find("texture coordinate index 2 is not one of the 0"),
            std::string::npos);
  EXPECT_NE(error_for(write("cont.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 \\\n 3\n"))
                .find(":4: a line continued with \\ is not supported"),
            std::string::npos);
  EXPECT_NE(error_for(write("nofaces.obj", "v 0 0 0\n")).find("has no triangles"),
            std::string::npos);
}

// Found by make fuzz: Assimp reads an OBJ statement by its line's first character, so
// "f1 9" is a face of index 9 to it, an indented "v" no vertex, a "v" of 5 numbers adds
// none. Statements that would read differently are refused.
TEST_F(MeshFiles, ObjStatementsThatAssimpWouldReadDifferentlyAreRefused) {
  const std::string triangle = "v 4 0 3\nv 3 1 4\nv 1 2 3\nf 1 2 3\n";
  EXPECT_NE(error_for(write("f1.obj", triangle + "f1 9\n"))
                .find(":5: unknown statement \"f1\" (Assimp would read it as f)"),
            std::string::npos);
  EXPECT_NE(error_for(write("indent.obj", "v 0 0 0\n v 1 0 0\nv 0 1 0\nf 1 2 3\n"))
                .find(":2: a statement not at the beginning of its line"),
            std::string::npos);
  EXPECT_NE(error_for(write("five.obj", "v 0 0 0 1 1\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"))
                .find(":1: v takes 3 numbers (x y z), 4 (x y z w) or 6 (x y z r g b), not 5"),
            std::string::npos);
  EXPECT_NE(error_for(write("cstype.obj", triangle + "cstype bspline\n")).find("cstype"),
            std::string::npos);
  EXPECT_NE(error_for(write("comment.obj", triangle + "f 1 2 3 # one\n"))
                .find(":5: a comment after a face, line or point"),
            std::string::npos);
  // ".5" is no number to Assimp: the vertex is dropped and its failure leaks meshes.
  EXPECT_NE(error_for(write("dot.obj", "v 0 0 0\nv 1 0 .5\nv 0 1 0\nf 1 2 3\n"))
                .find(":2: \".5\" must begin with a digit or a sign"),
            std::string::npos);
  // What reads alike stays readable: a comment after a vertex, a weight, colours, signs.
  EXPECT_EQ(load_mesh(write("ok.obj", "v 0 0 0 1 # origin\nv 2 0 -.5 2\nv 0 +1 0 1 0 0\nf 1 2 3\n"))
                .indices.size(),
            3u);
}

// Assimp opens the material files an OBJ names from the working directory: a FIFO there
// would block it for ever. Their names are taken out before Assimp sees the file.
TEST_F(MeshFiles, AnObjNamingAFifoAsItsMaterialsDoesNotBlock) {
  const fs::path cwd = fs::current_path();
  fs::current_path(dir_);
  ASSERT_EQ(::mkfifo((dir_ / "materials.mtl").c_str(), 0600), 0);
  const Mesh mesh =
      load_mesh(write("fifo.obj", "mtllib materials.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"));
  fs::current_path(cwd);
  EXPECT_EQ(mesh.indices.size(), 3u);
}

TEST_F(MeshFiles, OnlyRegularFilesOfAKnownFormatWithinTheCapAreRead) {
  const fs::path fifo = dir_ / "fifo.ply";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_EQ(error_for(fifo),
            "mesh " + fifo.string() + ": cannot read mesh: not a regular file (a FIFO)");
  EXPECT_EQ(error_for("/dev/zero"),
            "mesh /dev/zero: not a mesh format ostd reads (expected a .ply, .stl or .obj file)");
  const fs::path other = write("jaw.3ds", "whatever");
  EXPECT_EQ(error_for(other), "mesh " + other.string() +
                                  ": not a mesh format ostd reads (expected a .ply, .stl or "
                                  ".obj file)");
  EXPECT_EQ(load_mesh(write("UPPER.PLY", binary_ply(kTriangle, {{0, 1, 2}}))).indices.size(), 3u);
}

// Assimp ends a line at \r, \f or \0 where the checker saw a separator (found by make
// fuzz): such a character inside a line is refused, so both read the same values.
TEST_F(MeshFiles, AControlCharacterInsideALineIsRefused) {
  const fs::path ply = write("ff.ply", ascii_ply("0 0 0\n1 0\f0\n0 1 0\n", 3, "3 0 1 2\n", 1));
  EXPECT_EQ(error_for(ply),
            "mesh " + ply.string() + ":11: a control character (0x0C) inside a line");
  const fs::path stl = write("cr.stl", "solid t\nfacet normal 0\r\r 0 1\nendsolid t\n");
  EXPECT_EQ(error_for(stl),
            "mesh " + stl.string() + ":2: a control character (0x0D) inside a line");
  // Two signs are no number, though from_chars without the '+' would read one.
  EXPECT_NE(error_for(write("signs.obj", "v 0 0 0\nv 1 +-2 0\nv 0 1 0\nf 1 2 3\n"))
                .find(":2: \"+-2\" is not a number"),
            std::string::npos);
  // CRLF line ends are line ends, not characters inside a line.
  EXPECT_EQ(
      load_mesh(write("crlf.obj", "v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\n")).indices.size(),
      3u);
}

}  // namespace
}  // namespace ostd::overlay
