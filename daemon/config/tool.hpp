#pragma once
// The tracked handpiece: its markers and its nominal geometry (the tool file, named by the
// config's [tool] file; see config/tools/handpiece.toml), and what a pivot calibration
// measured of it (the tool calibration file, [tool] calibration). Read by tool_parser.hpp.
#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "daemon/config/case.hpp"

namespace ostd::config {

struct Tool {
  std::filesystem::path file;
  std::string name;
  // The rigid marker cluster fixed to the handpiece. Each marker's T_case_marker is here
  // T_tool_marker: the tool frame plays the part the case frame plays for the jaw's
  // layout, so that the tracker and the simulated camera take both bodies alike.
  std::vector<LayoutMarker> markers;
  // The drilling direction in the tool frame (unit length): from the handpiece towards
  // the bur's tip and on into the bone.
  std::array<double, 3> axis{0, 0, -1};
  // Where the bur's tip sits in the tool frame by the handpiece's drawing, mm; the pivot
  // calibration measures it (ToolCalibration::tip_mm), and the simulated camera renders
  // the tool with this tip as its truth.
  std::optional<std::array<double, 3>> tip_mm;
};

// The tool calibration file: the tip a pivot calibration found, in the tool frame.
struct ToolCalibration {
  std::filesystem::path file;
  std::string tool;    // the tool file's name = "..." it was made for
  std::string method;  // "pivot"
  std::string date;    // UTC ISO 8601
  std::array<double, 3> tip_mm{};
  std::array<double, 3> axis{0, 0, -1};  // unit; from the tool file's geometry
  std::array<double, 3> pivot_mm{};      // the divot, in the frame the frames were solved in
  double rms_mm = 0;                     // the pivot fit's RMS residual
  double rotation_span_deg = 0;          // the narrower of the two widest swings
  int frames = 0;                        // frames the fit used

  bool operator==(const ToolCalibration&) const = default;
};

}  // namespace ostd::config
