#pragma once
// The bytes of a mesh file checked before Assimp reads them. Assimp 5.2 crashed on a PLY
// face with an index out of range, on a binary PLY cut short by 3 bytes, on a face of
// fewer than 3 indices and on a binary list count of 4 (SIGBUS), and a 200-byte PLY
// declaring 10^8 vertices took 91 s and 6 GB before failing. So each format ostd reads
// is walked here once, by its own rules: counts checked against the file size before
// anything is allocated, every record inside the file, indices in range, faces
// complete, coordinates finite and of a size a dental model can have.
#include <optional>
#include <string>
#include <string_view>

namespace ostd::overlay {

enum class MeshFormat { kPly, kStl, kObj };

// By the file's extension, in any case: .ply, .stl, .obj.
std::optional<MeshFormat> mesh_format_of(std::string_view file_name);
inline constexpr std::string_view kMeshFormats = ".ply, .stl or .obj";

// Coordinates are millimetres: a metre is a large model, so anything beyond this is a
// unit mistake or garbage, and would lose the float precision the renderer works in.
inline constexpr double kMaxCoordinateMm = 1e6;

// Throws ostd::Error "mesh NAME: why" or "mesh NAME:LINE: why" (ASCII formats) when the
// bytes are not a complete, consistent mesh of `format` with at least one face.
void check_mesh_bytes(std::string_view bytes, MeshFormat format, const std::string& name);

// What Assimp may be given of an OBJ file: the same bytes with its mtllib lines made
// comments, because Assimp would open the material files they name from the working
// directory (a FIFO there would block it), and a renderer of flat colours needs none.
std::string without_obj_material_libraries(std::string_view bytes);

}  // namespace ostd::overlay
