#pragma once
// A training case: the virtual objects registered to the marker. Read from a TOML file
// (see config/cases/example/case.toml) by config_parser.hpp; mesh paths are resolved
// against the case file's folder.
#include <array>
#include <filesystem>
#include <optional>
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

// A point picked in the scan and the same point measured on the model, for placing the
// scan in the case frame (a fiducial bead, a landmark of the jaw).
struct ScanFiducial {
  std::array<double, 3> scan_mm{};  // the scan's patient coordinates (DICOM's LPS), mm
  std::array<double, 3> case_mm{};  // the case frame, mm
};

// The case's scan (CT, CBCT, MR), drawn by ray casting with the meshes: the [volume] table.
struct CaseVolume {
  // A DICOM series' folder, or a NIfTI file (.nii, .nii.gz); relative to the case file.
  std::filesystem::path path;
  std::string series_uid;  // the series to take when the folder holds several
  // Where the scan's patient frame sits in the case frame: either a placement
  // (position_mm, rotation_deg; row-major 4×4 like the objects'), or fiducials, fitted
  // rigidly at load and refused when their RMS residual exceeds max_fre_mm.
  std::optional<std::array<double, 16>> T_case_patient;
  std::vector<ScanFiducial> fiducials;
  double max_fre_mm = 1.0;
  std::string transfer = "bone";  // a preset: "bone", "soft-tissue", "canal"
  // Or the case's own: control points [value (HU), r, g, b, opacity per mm] in increasing
  // value, and the steepest change (HU/mm) that is still given opacity (0: any).
  std::vector<std::array<double, 5>> transfer_points;
  double max_gradient_per_mm = 0;
  double window = 0, level = 0;  // HU; 0: the preset's own range
  double step_voxels = 0.5;
  double resolution_scale = 1.0;
  bool shading = true;
  // The region of interest, case frame (mm): only the scan's voxels inside it are kept.
  std::optional<std::array<double, 3>> roi_min_mm, roi_max_mm;
  // Points p of the case frame with n·p + d > 0 are cut away: [nx, ny, nz, d].
  std::optional<std::array<double, 4>> clip_plane;
  int max_side = 256;  // voxels per side after reduction at load (the GPU's 3-D texture)
};

// The planned implant and the drilling it asks for: the case file's [plan] table. The
// pilot hole runs from `entry_mm` (where the drill meets the bone) to `apex_mm` (its
// deepest point), both in the case frame; the trainee's hole is measured against it.
struct CasePlan {
  std::array<double, 3> entry_mm{};
  std::array<double, 3> apex_mm{};
  double diameter_mm = 0;  // the implant's
  double length_mm = 0;    // the implant's; the hole's depth is |apex − entry|
  // The drill tip may come no closer than this to the nerve; closer sounds the alarm.
  double safety_margin_mm = 2.0;
  // The case object (its mesh) that is the nerve the margin is kept from.
  std::string nerve_object = "nerve_canal";
};

struct Case {
  std::filesystem::path file;
  std::string name;
  std::vector<CaseObject> objects;
  std::optional<CaseVolume> volume;
  // Empty: no layout in the case file; the markers of [tracking] marker_ids are then
  // alternatives, each at the case frame's origin, and the first one seen carries the pose.
  std::vector<LayoutMarker> markers;
  std::optional<CasePlan> plan;  // no [plan] table: a case to look at, not to drill
};

}  // namespace ostd::config
