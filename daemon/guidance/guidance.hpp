#pragma once
// The drilling guidance (issue 13): the live figures of a drill against the case's plan,
// the nerve alarm, and the final hole a drilling made. Pure geometry on Eigen: no GL, no
// devices, no clock; every position is in the case frame, in millimetres.
//
// The words used throughout:
//   planned axis   the line through plan.entry_mm and plan.apex_mm, directed entry → apex
//                  (into the bone); `a` below, a unit vector.
//   entry plane    the plane through plan.entry_mm perpendicular to the planned axis.
//   depth          of a point p: (p − entry)·a, how far past the entry plane it is along
//                  the planned axis (negative above it, before the drill has entered).
//   drill direction  a unit vector along the bur from the handpiece toward the tip: the
//                  way the drill advances. Aligned with the plan it equals `a`.
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "daemon/config/case.hpp"

namespace ostd::guidance {

// ---- the nerve -------------------------------------------------------------------------

// The nerve canal's surface as a triangle mesh in the case frame, with a bounding-volume
// hierarchy (Eigen's KdBVH) over its triangles, so that the nearest point costs a few
// dozen triangle tests however fine the mesh (a CBCT segmentation has 10⁵ triangles).
class NerveSurface {
 public:
  // positions in the object's own millimetres (as overlay::Mesh holds them), three
  // indices per triangle, and the object's placement (config::CaseObject::T_marker_object:
  // object → case frame). Throws ostd::Error if there is no triangle or an index is past
  // the positions.
  NerveSurface(std::span<const Eigen::Vector3f> positions, std::span<const uint32_t> indices,
               const Eigen::Matrix4d& T_case_object = Eigen::Matrix4d::Identity());
  ~NerveSurface();
  NerveSurface(NerveSurface&&) noexcept;
  NerveSurface& operator=(NerveSurface&&) noexcept;

  struct Nearest {
    // To the surface; negative inside it (the tip in the canal). Inside is decided by the
    // mesh's winding number (> 1/2), which holds for a closed mesh of either orientation
    // and for one with small holes.
    double distance_mm = 0;
    Eigen::Vector3d point_mm = Eigen::Vector3d::Zero();  // the surface's nearest point
  };
  Nearest nearest(const Eigen::Vector3d& p_mm) const;

  std::size_t triangle_count() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The colour of the nerve distance, by the plan's safety margin m:
//   kRed    distance < m        (the alarm is on)
//   kAmber  m ≤ distance < 2 m  (one more margin's worth of bone)
//   kGreen  distance ≥ 2 m
enum class Band { kGreen, kAmber, kRed };
Band band_for(double nerve_distance_mm, double safety_margin_mm);
const char* to_string(Band band);  // "green", "amber", "red"

// ---- the live figures --------------------------------------------------------------------

struct DrillPose {
  Eigen::Vector3d tip_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // normalised by compute_figures
};

struct Figures {
  // The tip's offset from the planned axis, perpendicular to it: tip − its foot on the
  // axis. Before the drill enters this is where the tip stands over the entry point (its
  // offset in the entry plane), after it how far the hole wanders off the axis: one
  // definition throughout, so the figure does not jump as the tip crosses the plane.
  Eigen::Vector3d lateral_offset_mm = Eigen::Vector3d::Zero();
  double entry_offset_mm = 0;  // |lateral_offset_mm|
  // The drill direction's part perpendicular to the planned axis: where the drill leans,
  // |tilt| = sin(angle_deg) (for angles up to 90°).
  Eigen::Vector3d tilt = Eigen::Vector3d::Zero();
  double angle_deg = 0;  // between the drill direction and the planned axis, 0 to 180
  double depth_mm = 0;   // the tip's depth (see above)
  // To the apex along the planned axis: plan depth − depth_mm; negative past the apex.
  double depth_remaining_mm = 0;
  double nerve_distance_mm = 0;  // NerveSurface::nearest's, signed
  Eigen::Vector3d nerve_point_mm = Eigen::Vector3d::Zero();
  Band band = Band::kGreen;
  bool within_margin = false;  // nerve_distance_mm < plan.safety_margin_mm: the alarm's rule
};

// The figures of one drill pose. The plan must have entry ≠ apex (the case parser sees
// to it); a zero drill direction gives angle 0 and no tilt.
Figures compute_figures(const config::CasePlan& plan, const NerveSurface& nerve,
                        const DrillPose& drill);
// The same in two halves, for a replay that has the recorded nerve distance but no mesh:
// the figures against the plan alone (the nerve's left at their defaults), and the nerve
// distance with its band and the alarm's rule.
Figures plan_figures(const config::CasePlan& plan, const DrillPose& drill);
void set_nerve_distance(Figures& figures, const config::CasePlan& plan, double nerve_distance_mm);

// The nerve alarm. Rule, without hysteresis: it is on exactly while the last figures
// observed had the tip closer to the nerve than the safety margin (Figures::within_margin,
// strictly closer: at the margin itself it is off), so it fires on the first frame inside
// the margin and clears on the first frame at or beyond it. A frame without a drill pose
// (the tool lost) is not observed and leaves the alarm as it was: a tip last seen inside
// the margin is not assumed to have left it.
class NerveAlarm {
 public:
  enum class Change { kNone, kFired, kCleared };
  Change observe(const Figures& figures);
  bool active() const { return active_; }
  void reset() { active_ = false; }

 private:
  bool active_ = false;
};

// ---- the final hole ----------------------------------------------------------------------

// The hole a drilling left, from the tip positions recorded over it (in order; any
// rate). Its samples are the positions past the entry plane (depth > 0); its axis is
// their principal direction (least squares line), directed into the bone; its entry is
// where that axis meets the plan's entry plane, its apex the point of the axis the
// deepest sample projects to. One hole per sequence: give the frames of one drilling.
struct Hole {
  Eigen::Vector3d entry_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d apex_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  // unit, into the bone
  std::size_t samples = 0;                          // tip positions past the entry plane
  double rms_from_axis_mm = 0;  // their RMS distance from the axis: how straight it was
};

// The hole, or nullopt with the reason in *why: the tip never went past the entry plane,
// or not far enough along a line (less than kMinHoleMm) to give an axis.
inline constexpr double kMinHoleMm = 0.5;
std::optional<Hole> find_hole(const config::CasePlan& plan,
                              std::span<const Eigen::Vector3d> tip_positions_mm,
                              std::string* why = nullptr);

// The hole against the plan, as dynamic navigation studies report it.
struct Deviation {
  double entry_mm = 0;         // |hole entry − plan entry| (both lie in the entry plane)
  double apex_mm = 0;          // |hole apex − plan apex|, in 3-D
  double apex_lateral_mm = 0;  // its part perpendicular to the planned axis
  double angle_deg = 0;        // between the hole's axis and the planned axis
  double depth_error_mm = 0;   // (hole apex − plan apex)·a: positive deeper than planned
};
Deviation deviation_of(const config::CasePlan& plan, const Hole& hole);

}  // namespace ostd::guidance
