#pragma once
// The frame loop's drilling guidance (issue 13): from one frame's filtered poses of the
// jaw and the handpiece, the drill's tip and axis in the case frame, the live figures
// against the case's plan (daemon/guidance) and the nerve alarm's state, written into
// the frame's record, from which the picture is drawn (sessions::recorded_draw_params)
// and the buzzer is driven. No devices and no drawing here.
// Conventions: see daemon/model/transform.hpp (T_a_b maps b into a; millimetres).
#include <optional>
#include <ostream>

#include <Eigen/Core>

#include "daemon/config/case.hpp"
#include "daemon/guidance/guidance.hpp"
#include "daemon/sessions/session_record.hpp"

namespace ostd::runtime {

struct Session;

// The tool's tip and drilling axis in the tool frame, from its pivot calibration.
struct ToolTip {
  Eigen::Vector3d tip_tool = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis_tool = -Eigen::Vector3d::UnitZ();  // unit
};

class DrillGuide {
 public:
  // `tip`: none while the tool is not calibrated (its pose alone is recorded). `plan`
  // and `nerve` (the plan's nerve object): none for a case to look at, not to drill;
  // the tip is recorded, without figures.
  DrillGuide(std::optional<ToolTip> tip, std::optional<config::CasePlan> plan,
             std::optional<guidance::NerveSurface> nerve);

  // A frame with the jaw's pose and the tool's (each filtered, camera frame; null: not
  // tracked in this frame): fills sample.tip_case_mm and axis_case when both and the tip
  // are known, and with a plan sample.guidance (the figures, and the alarm's state,
  // which a frame without the tip leaves as it was). Returns the alarm's change.
  guidance::NerveAlarm::Change update(sessions::FrameSample& sample,
                                      const Eigen::Matrix4d* T_cam_case,
                                      const Eigen::Matrix4d* T_cam_tool);

  // A picture without a camera frame: nothing is known of the tip, and the alarm is
  // cleared rather than held (the display says NO CAMERA, the buzzer stops) until a
  // frame sees the tip again. Returns the alarm's change.
  guidance::NerveAlarm::Change camera_down();

  const config::CasePlan* plan() const { return plan_ ? &*plan_ : nullptr; }
  bool alarm_active() const { return alarm_.active(); }
  bool has_tip() const { return tip_.has_value(); }

 private:
  std::optional<ToolTip> tip_;
  std::optional<config::CasePlan> plan_;
  std::optional<guidance::NerveSurface> nerve_;
  guidance::NerveAlarm alarm_;
};

// The guide of a session with a tool, or none without one. Logs what it can do: the
// tool, whether its tip is calibrated, and whether the case has a plan to guide it by.
// Throws ostd::Error when the plan's nerve object has no triangles.
std::optional<DrillGuide> make_drill_guide(const Session& session, std::ostream& log);

}  // namespace ostd::runtime
