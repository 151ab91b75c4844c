#pragma once
// A training case: the virtual objects registered to the marker. Read from a TOML file
// (see config/cases/example/case.toml) by config_parser.hpp; mesh paths are resolved
// against the case file's folder.
#include <array>
#include <filesystem>
#include <string>
#include <vector>

namespace ostd::config {

struct CaseObject {
  std::string name;                           // "jaw", "nerve_canal", ...
  std::filesystem::path mesh;                 // PLY/OBJ/STL, millimetres, in the object's frame
  std::array<double, 4> rgba = {1, 1, 1, 1};  // linear colour and opacity, 0..1
  bool lit = true;                            // false: flat colour, no shading
  // T_marker_object: object coordinates → marker coordinates, row-major 4×4, millimetres.
  std::array<double, 16> T_marker_object = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
};

struct Case {
  std::filesystem::path file;
  std::string name;
  std::vector<CaseObject> objects;
};

}  // namespace ostd::config
