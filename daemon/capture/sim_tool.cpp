#include "daemon/capture/sim_tool.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <Eigen/Geometry>

#include "daemon/common/error.hpp"
#include "daemon/model/transform.hpp"

namespace ostd::capture {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kStartAboveMm = 30.0;

Eigen::Vector3d vec(const std::array<double, 3>& a) {
  return {a[0], a[1], a[2]};
}

// Along the polyline `points` at `s` (0..1) of its length.
Eigen::Vector3d along(const std::vector<Eigen::Vector3d>& points, double s) {
  double total = 0;
  for (std::size_t i = 1; i < points.size(); ++i) total += (points[i] - points[i - 1]).norm();
  double left = std::clamp(s, 0.0, 1.0) * total;
  for (std::size_t i = 1; i < points.size(); ++i) {
    const double length = (points[i] - points[i - 1]).norm();
    if (left <= length && length > 0)
      return points[i - 1] + (left / length) * (points[i] - points[i - 1]);
    left -= length;
  }
  return points.back();
}

}  // namespace

SimTool SimTool::from(const config::Tool& tool, const std::optional<config::CasePlan>& plan) {
  if (!tool.tip_mm) {
    throw Error("sim: the tool file " + tool.file.string() +
                " has no geometry.tip_mm, the tip the simulated camera renders the tool with");
  }
  SimTool t;
  t.markers = tool.markers;
  t.tip_tool = vec(*tool.tip_mm);
  t.axis_tool = vec(tool.axis).normalized();
  t.plan = plan;
  return t;
}

Eigen::Vector3d DrillingScript::tip_at(double s) const {
  if (s < kApproach) return start + (s / kApproach) * (entry - start);
  if (s < kDrilled) {
    std::vector<Eigen::Vector3d> down{entry};
    if (waypoint) down.push_back(*waypoint);
    down.push_back(bottom);
    return along(down, (s - kApproach) / (kDrilled - kApproach));
  }
  if (s < kHeld) return bottom;
  return along({bottom, entry, start}, (s - kHeld) / (1.0 - kHeld));
}

DrillingScript drilling_script(const config::SimConfig& sim, const config::CasePlan& plan) {
  DrillingScript d;
  d.planned_entry = vec(plan.entry_mm);
  d.planned_apex = vec(plan.apex_mm);
  const Eigen::Vector3d planned = d.planned_apex - d.planned_entry;
  if (!(planned.norm() > 1e-6)) throw Error("sim: the plan's entry and apex are the same point");
  d.planned_axis = planned.normalized();
  d.entry = d.planned_entry + vec(sim.entry_offset_mm);
  // Tilted about the case's y axis, or its x axis when the plan runs along y.
  Eigen::Vector3d about = Eigen::Vector3d::UnitY();
  if (std::abs(d.planned_axis.dot(about)) > 0.9) about = Eigen::Vector3d::UnitX();
  about = (about - about.dot(d.planned_axis) * d.planned_axis).normalized();
  d.axis = Eigen::AngleAxisd(sim.drill_tilt_deg * kDeg, about) * d.planned_axis;
  d.tilt_deg = std::abs(sim.drill_tilt_deg);
  d.depth_mm = sim.drill_depth_mm > 0 ? sim.drill_depth_mm : planned.norm();
  d.bottom = d.entry + d.depth_mm * d.axis;
  if (sim.drill_waypoint_mm.size() == 3) {
    d.waypoint = Eigen::Vector3d(sim.drill_waypoint_mm[0], sim.drill_waypoint_mm[1],
                                 sim.drill_waypoint_mm[2]);
  }
  d.start = d.entry - kStartAboveMm * d.axis;
  return d;
}

Eigen::Matrix3d drilling_orientation(const SimTool& tool, const Eigen::Vector3d& axis_case) {
  // The tool's axis goes onto the drilling axis; then the card's normal (z) is turned
  // towards the case's +z, or, when the axis runs along that normal (the card square to
  // the bur), the card's y towards the case's y. Each pair is made square to its axis.
  const auto basis = [](const Eigen::Vector3d& first, const Eigen::Vector3d& towards,
                        const Eigen::Vector3d& fallback) {
    Eigen::Vector3d second = towards - towards.dot(first) * first;
    if (second.norm() < 0.1) second = fallback - fallback.dot(first) * first;
    second.normalize();
    Eigen::Matrix3d B;
    B << first, second, first.cross(second);
    return B;
  };
  const bool along_normal = std::abs(tool.axis_tool.z()) > 0.95;
  const Eigen::Vector3d secondary =
      along_normal ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitZ();
  const Eigen::Matrix3d E = basis(tool.axis_tool, secondary, Eigen::Vector3d::UnitX());
  const Eigen::Matrix3d F = basis(axis_case.normalized(), secondary, Eigen::Vector3d::UnitX());
  return F * E.transpose();
}

Eigen::Matrix4d sim_tool_pose(const config::SimConfig& sim, const SimTool& tool, uint64_t n,
                              uint64_t frames) {
  const double s = frames > 0 ? static_cast<double>(n % frames) / static_cast<double>(frames) : 0;
  if (sim.path == "pivot") {
    // Two turns round a cone of swing_deg, then two of half of it, the handpiece turning
    // about its own axis as it goes.
    const double phi = 4 * std::numbers::pi * (s < 0.5 ? 2 * s : 2 * s - 1);
    const double cone = (s < 0.5 ? 1.0 : 0.5) * sim.swing_deg * kDeg;
    const double twist = 0.5 * sim.swing_deg * kDeg * std::sin(phi);
    const Eigen::Matrix3d upright = drilling_orientation(tool, -Eigen::Vector3d::UnitZ());
    const Eigen::Matrix3d R =
        Eigen::AngleAxisd(cone, Eigen::Vector3d(std::cos(phi), std::sin(phi), 0)) * upright *
        Eigen::AngleAxisd(twist, tool.axis_tool);
    const Eigen::Vector3d pivot = vec(sim.pivot_mm);
    return model::make_rigid(R, pivot - R * tool.tip_tool);
  }
  if (sim.path == "drilling") {
    if (!tool.plan) throw Error("sim: path \"drilling\" needs the case's [plan]");
    const DrillingScript d = drilling_script(sim, *tool.plan);
    const Eigen::Matrix3d R = drilling_orientation(tool, d.axis);
    return model::make_rigid(R, d.tip_at(s) - R * tool.tip_tool);
  }
  throw Error("sim: the tool moves along path \"pivot\" or \"drilling\" only, not \"" + sim.path +
              "\"");
}

}  // namespace ostd::capture
