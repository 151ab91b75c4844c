#pragma once
// What the frame loop knows of each camera frame once it is on the display: when it was
// captured and shown, and where the jaw and the handpiece were, each with its tracking
// state. Handed out through LoopOptions::on_frame, so that a session recording or the
// drilling guidance can take it without the loop knowing of either. Conventions: see
// daemon/model/transform.hpp (T_a_b maps b into a; millimetres).
#include <cstdint>
#include <optional>

#include <Eigen/Core>

#include "overlay/renderer.hpp"

namespace ostd::runtime {

// The tool's tip and drilling axis in the tool frame, from its pivot calibration.
struct ToolTip {
  Eigen::Vector3d tip_tool = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis_tool = -Eigen::Vector3d::UnitZ();  // unit
};

// One tracked body (the jaw's case, or the tool) in one frame.
struct BodyRecord {
  // kTracking or kLowConfidence when a checked pose was found in this frame (low
  // confidence: the planar ambiguity was not settled), kLost when none was (out of view,
  // hidden, or a pose that did not explain the frame), kNoCamera never.
  overlay::TrackingState state = overlay::TrackingState::kLost;
  // The body frame → camera at the capture time, after the pose filter (not predicted
  // forward): the pose the overlay is drawn from, less the prediction. Identity when lost.
  Eigen::Matrix4d T_cam_body = Eigen::Matrix4d::Identity();
  // The pose measured in this frame, before the filter; identity when lost.
  Eigen::Matrix4d T_cam_body_measured = Eigen::Matrix4d::Identity();
  bool tracked() const { return state != overlay::TrackingState::kLost; }
};

struct FrameRecord {
  uint64_t sequence = 0;     // the source's frame sequence number
  int64_t t_capture_us = 0;  // CLOCK_MONOTONIC, when the sensor finished the frame
  // CLOCK_MONOTONIC, when the frame's picture went on the display (the page flip, or the
  // end of the offscreen draw); std::nullopt while the display's output is gone.
  std::optional<int64_t> t_present_us;
  BodyRecord jaw;  // T_cam_body is T_cam_case: the case frame the plan is in
  // Set when the config names a tool: T_cam_body is T_cam_tool.
  std::optional<BodyRecord> tool;
  // The tip and the drilling axis (unit) in the camera frame, from T_cam_tool (filtered)
  // and the tool's calibration; set when the tool is tracked and a calibration exists.
  std::optional<Eigen::Vector3d> tip_cam;
  std::optional<Eigen::Vector3d> axis_cam;
};

}  // namespace ostd::runtime
