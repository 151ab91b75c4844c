#include "daemon/runtime/drill_guide.hpp"

#include <utility>

#include "daemon/common/error.hpp"
#include "daemon/model/transform.hpp"
#include "daemon/runtime/session.hpp"

namespace ostd::runtime {

DrillGuide::DrillGuide(std::optional<ToolTip> tip, std::optional<config::CasePlan> plan,
                       std::optional<guidance::NerveSurface> nerve)
    : tip_(std::move(tip)), plan_(std::move(plan)), nerve_(std::move(nerve)) {
  // No figures without the nerve they keep the tip from, or without a tip to measure.
  if (!nerve_ || !tip_) plan_.reset();
}

guidance::NerveAlarm::Change DrillGuide::update(sessions::FrameSample& sample,
                                                const Eigen::Matrix4d* T_cam_case,
                                                const Eigen::Matrix4d* T_cam_tool) {
  if (T_cam_case != nullptr && T_cam_tool != nullptr && tip_) {
    // The handpiece relative to the jaw: what the head's own motion does not change.
    const Eigen::Matrix4d T_case_tool = model::invert_rigid(*T_cam_case) * *T_cam_tool;
    sample.tip_case_mm = model::transform_point(T_case_tool, tip_->tip_tool);
    sample.axis_case = (T_case_tool.topLeftCorner<3, 3>() * tip_->axis_tool).normalized();
  }
  if (!plan_) return guidance::NerveAlarm::Change::kNone;
  sessions::GuidanceSample g;
  guidance::NerveAlarm::Change change = guidance::NerveAlarm::Change::kNone;
  if (sample.tip_case_mm && sample.axis_case) {
    const guidance::Figures f =
        guidance::compute_figures(*plan_, *nerve_, {*sample.tip_case_mm, *sample.axis_case});
    change = alarm_.observe(f);
    g.entry_offset_mm = f.entry_offset_mm;
    g.angle_deg = f.angle_deg;
    g.depth_remaining_mm = f.depth_remaining_mm;
    g.nerve_mm = f.nerve_distance_mm;
  }
  g.alarm = alarm_.active();
  sample.guidance = g;
  return change;
}

guidance::NerveAlarm::Change DrillGuide::camera_down() {
  if (!alarm_.active()) return guidance::NerveAlarm::Change::kNone;
  alarm_.reset();
  return guidance::NerveAlarm::Change::kCleared;
}

std::optional<DrillGuide> make_drill_guide(const Session& session, std::ostream& log) {
  if (!session.tool) return std::nullopt;
  log << "ostd: tool \"" << session.tool->name << "\" (" << session.tool->markers.size()
      << " marker(s)), ";
  std::optional<ToolTip> tip;
  if (session.tool_calibration) {
    const config::ToolCalibration& c = *session.tool_calibration;
    tip = ToolTip{Eigen::Vector3d(c.tip_mm[0], c.tip_mm[1], c.tip_mm[2]),
                  Eigen::Vector3d(c.axis[0], c.axis[1], c.axis[2]).normalized()};
    log << "tip calibrated " << c.date << " (RMS " << c.rms_mm << " mm)";
  } else {
    log << "tip not calibrated (ostd calibrate tool): its pose alone is recorded";
  }
  const std::optional<config::CasePlan>& plan = session.case_description.plan;
  std::optional<guidance::NerveSurface> nerve;
  if (plan) {
    for (const overlay::SceneObject& o : session.scene) {
      if (o.name != plan->nerve_object) continue;
      try {
        nerve.emplace(o.mesh.positions, o.mesh.indices, o.T_marker_object);
      } catch (const Error& e) {
        throw Error(session.case_description.file.string() + ": plan.nerve_object \"" +
                    plan->nerve_object + "\": " + e.what());
      }
      break;
    }
    if (tip) {
      log << "; guidance by the plan of \"" << session.case_description.name << "\", nerve \""
          << plan->nerve_object << "\" (" << (nerve ? nerve->triangle_count() : 0)
          << " triangles), safety margin " << plan->safety_margin_mm << " mm";
    }
  } else if (tip) {
    log << "; the case has no [plan]: no guidance";
  }
  log << std::endl;
  return DrillGuide(std::move(tip), plan, std::move(nerve));
}

}  // namespace ostd::runtime
