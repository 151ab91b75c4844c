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

// One marker of the case's rigid marker layout: several markers fixed around the jaw model
// (a marker board, or the faces of a cube) whose poses relative to one another are known,
// so that the pose survives a hidden marker and gains accuracy from all the corners seen.
struct LayoutMarker {
  int id = 0;             // in [tracking] dictionary
  double size_mm = 50.0;  // the black square's side
  // T_case_marker: this marker's coordinates (OpenCV ArUco: origin at its centre, x right,
  // y up, z out of the marker) → the case frame the objects are placed in; row-major 4×4.
  std::array<double, 16> T_case_marker = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
};

struct Case {
  std::filesystem::path file;
  std::string name;
  std::vector<CaseObject> objects;
  // Empty: no layout in the case file; the markers of [tracking] marker_ids are then
  // alternatives, each at the case frame's origin, and the first one seen carries the pose.
  std::vector<LayoutMarker> markers;
};

}  // namespace ostd::config
