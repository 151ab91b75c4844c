#pragma once
// What a training session records: who trained on which case with which calibrations,
// every frame's poses of the jaw and the handpiece with their tracking state and the
// guidance figures the trainee saw, the events (alarms, presses, reloads), and now and
// then the camera's picture. Plain values only: the file format (session_file.hpp) and
// the frame loop both speak this, and neither knows the other.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace ostd::sessions {

// How far a body's pose could be trusted in a frame; the same four states the display
// shows (overlay::TrackingState), spelled out in the file.
enum class BodyState { kTracking, kLowConfidence, kLost, kNoCamera };
std::string_view to_string(BodyState state);
// Throws ostd::Error naming `text` and the states there are.
BodyState body_state_from_string(std::string_view text);

// A tracked body in one frame. `T_cam_body` (body → camera, mm) is set whenever the
// body was drawn (kTracking, kLowConfidence).
struct BodySample {
  BodyState state = BodyState::kLost;
  std::optional<Eigen::Matrix4d> T_cam_body;
};

// The live guidance of a frame, as the display showed it; set in every frame of a case
// with a plan and a tool. The figures are those of the frame's tip (FrameSample::
// tip_case_mm) and mean nothing without it (the file holds NULL there); `alarm` is
// guidance::NerveAlarm's state, which a frame without the tip leaves as it was.
struct GuidanceSample {
  double entry_offset_mm = 0;
  double angle_deg = 0;
  double depth_remaining_mm = 0;
  double nerve_mm = 0;
  bool alarm = false;
};

struct FrameSample {
  uint64_t frame = 0;        // counted from 0 in the session
  int64_t t_capture_us = 0;  // CLOCK_MONOTONIC
  int64_t t_present_us = 0;  // on the display; 0 when not known
  BodySample jaw;            // T_cam_body: the case frame's pose as measured
  // The case frame's pose the picture was drawn with (filtered and predicted to the
  // display's time): what `ostd replay` draws again.
  std::optional<Eigen::Matrix4d> T_cam_case_drawn;
  BodySample tool;  // the handpiece's frame, when the config names a tool
  // The drill tip and axis (unit) in the case frame, when both bodies and the tool's
  // calibration are known.
  std::optional<Eigen::Vector3d> tip_case_mm, axis_case;
  std::optional<GuidanceSample> guidance;
  double brightness = 1.0;  // the overlay's intensity, 0..1
};

struct SessionEvent {
  int64_t t_us = 0;    // CLOCK_MONOTONIC
  uint64_t frame = 0;  // the frame it happened at
  std::string kind;    // "alarm-on", "alarm-off", "press", "reload", ...
  std::string detail;  // free text for a person
};

// The session's facts, as key → value text (see session_file.hpp for the keys written).
using SessionInfo = std::vector<std::pair<std::string, std::string>>;

}  // namespace ostd::sessions
