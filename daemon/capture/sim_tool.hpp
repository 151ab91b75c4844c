#pragma once
// The simulated camera's second rigid body: the handpiece's marker card, and the scripted
// motions it follows (sim.path "pivot" and "drilling"; see config/README.md, "The
// simulated tool"). Everything here is in the case frame, the frame the jaw's plan is in;
// the source turns it into the camera frame with the jaw's pose. Conventions: see
// daemon/model/transform.hpp (T_a_b maps b into a; millimetres).
#include <cstdint>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "daemon/config/case.hpp"
#include "daemon/config/config.hpp"
#include "daemon/config/tool.hpp"

namespace ostd::capture {

// What the simulated camera needs of the tool: its markers (T_case_marker is the marker's
// T_tool_marker), the truth it is rendered with, and the plan a drilling follows.
struct SimTool {
  std::vector<config::LayoutMarker> markers;
  Eigen::Vector3d tip_tool = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis_tool = -Eigen::Vector3d::UnitZ();  // unit
  std::optional<config::CasePlan> plan;

  // Throws ostd::Error when the tool file has no geometry.tip_mm (the truth to render).
  static SimTool from(const config::Tool& tool, const std::optional<config::CasePlan>& plan);
};

// The scripted drilling's truth, case frame: what a guidance or a report should measure.
struct DrillingScript {
  Eigen::Vector3d planned_entry = Eigen::Vector3d::Zero();
  Eigen::Vector3d planned_apex = Eigen::Vector3d::Zero();
  Eigen::Vector3d planned_axis = -Eigen::Vector3d::UnitZ();  // unit, entry → apex
  Eigen::Vector3d entry = Eigen::Vector3d::Zero();           // planned_entry + entry_offset_mm
  Eigen::Vector3d axis = -Eigen::Vector3d::UnitZ();          // unit, the drilled direction
  double tilt_deg = 0;                               // the angle between axis and planned_axis
  double depth_mm = 0;                               // from entry along axis to the deepest point
  Eigen::Vector3d bottom = Eigen::Vector3d::Zero();  // entry + depth_mm · axis
  std::optional<Eigen::Vector3d> waypoint;           // passed through on the way down
  Eigen::Vector3d start = Eigen::Vector3d::Zero();   // where the tip comes from: 30 mm above

  // The tip at `s` of the path, 0 (start) to 1 (back at the start): approach over the
  // first fifth, drilling to the bottom (through the waypoint) at constant speed over the
  // next half, held there a tenth, and drawn back out straight over the rest.
  Eigen::Vector3d tip_at(double s) const;
  // The fraction of the path at which the drilling reaches the bottom, and leaves it.
  static constexpr double kApproach = 0.2, kDrilled = 0.7, kHeld = 0.8;
};

// Throws ostd::Error when the plan's entry and apex coincide.
DrillingScript drilling_script(const config::SimConfig& sim, const config::CasePlan& plan);

// The tool's orientation when it drills along `axis_case` (unit, case frame): its drilling
// axis on it and its card turned towards the case's +z (towards the camera) as far as the
// axis allows.
Eigen::Matrix3d drilling_orientation(const SimTool& tool, const Eigen::Vector3d& axis_case);

// T_case_tool at frame n of a path of `frames` frames, for sim.path "pivot" or "drilling".
Eigen::Matrix4d sim_tool_pose(const config::SimConfig& sim, const SimTool& tool, uint64_t n,
                              uint64_t frames);

}  // namespace ostd::capture
