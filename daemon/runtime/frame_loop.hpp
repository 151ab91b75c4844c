#pragma once
// The daemon's one loop: capture → detect → pose → filter and prediction → calibrated
// projection → render → present → status. The capture timestamp of each frame travels with it to
// the moment of presentation, so the latency in the status line is measured, not estimated.
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <ostream>
#include <string>

#include "daemon/capture/frame_source.hpp"
#include "daemon/config/config.hpp"
#include "daemon/model/calibration.hpp"
#include "daemon/recalibration/guided_spaam.hpp"
#include "daemon/runtime/drill_guide.hpp"
#include "daemon/sessions/session_record.hpp"
#include "daemon/tracking/marker_tracker.hpp"
#include "overlay/display.hpp"
#include "overlay/renderer.hpp"

namespace ostd::runtime {

class CalibrationReloader;
struct LoopSummary;

struct LoopOptions {
  int frames = 0;                  // stop after this many frames; 0 = until stopped
  double status_interval_s = 1.0;  // period of the status line
  // Non-live sources (sim:, images:, video:) are handed out at this rate so that the
  // loop behaves as with a camera; 0 = as fast as possible. Live sources set the pace.
  double pace_fps = 0.0;
  std::filesystem::path png;  // empty: no picture written
  int png_every = 0;          // 0: only the last frame, at the end
  double brightness = 1.0;
  config::FilterConfig filter;     // pose smoothing and prediction to display time
  std::ostream* status = nullptr;  // status lines go here (stderr in the daemon)
  // When set, asked once per frame, before the capture, whether the calibration file
  // changed; a new calibration is drawn with from that frame on (and a new tracker is
  // used when its intrinsics changed). The loop never stops for a refused file.
  CalibrationReloader* calibration_reloader = nullptr;
  // What a picture with the case's scan may take to draw and present, µs; over it the
  // ray casting's quality is lowered, and raised again when there is room (0: never).
  double scan_budget_us = 0;
  // When set, called after every presented frame with the counts so far (the soak
  // benchmark samples the process's memory from it).
  std::function<void(const LoopSummary&)> after_frame;
  // The box's devices. When set, called once per picture before it is drawn: handles
  // what the buttons did and returns the overlay's intensity (0..1), which then replaces
  // `brightness`.
  std::function<double()> poll_devices;
  // When set, called with every camera frame and what the tracker found in it (the
  // exposure loop measures the marker there and sets the source's exposure).
  std::function<void(const capture::Frame&, const tracking::TrackResult&, capture::FrameSource&)>
      after_tracking;
  // When set, the guided recalibration: told what every frame's tracking found (after
  // poll_devices, so a press made now is resolved with this frame), and what it says
  // (a crosshair, a message, the case hidden) drawn into the frame's picture.
  recalibration::FrameGuide* recalibration_guide = nullptr;
  // When set, called after every picture presented with what it showed, ready for the
  // session file: the frame's number (pictures counted from 0, "no camera" ones included),
  // times, the poses and states of the jaw and the tool, the drill's tip and figures, the
  // brightness; and the camera frame it was made from (null for a "no camera" picture).
  std::function<void(const sessions::FrameSample&, const capture::Frame*)> on_frame;
  // When set, told of what happened at the frame about to be recorded: the nerve alarm
  // on and off, a calibration taken into use or refused.
  std::function<void(const sessions::SessionEvent&)> on_event;
  // When set, the drilling guidance: the tool's tip and the figures against the case's
  // plan, computed for every camera frame and drawn with it (the tool's pose needs a
  // tracker with the tool's markers).
  DrillGuide* drill_guide = nullptr;
};

struct LoopSummary {
  uint64_t frames = 0;
  uint64_t tracked = 0;         // frames with a pose drawn (low_confidence included)
  uint64_t low_confidence = 0;  // of them, drawn as unsure (see overlay::TrackingState)
  // Frames with a pose that did not explain the frame (tracking::TrackResult::verified),
  // or whose size is not the calibration's: not drawn, shown as lost.
  uint64_t rejected = 0;
  uint64_t tool_tracked = 0;  // frames with the tool's pose checked (a tracker with a tool)
  uint64_t dropped = 0;       // frames the source skipped to stay on the newest one
  uint64_t no_camera = 0;     // pictures drawn in the "no camera" state (not in frames)
  // Pictures drawn while the display's output was gone (overlay::Display::output_problem):
  // counted in frames, but not in the latency, as they were never on screen.
  uint64_t not_shown = 0;
  int64_t latency_p50_us = 0;
  int64_t latency_p99_us = 0;
  double seconds = 0.0;
};

// `tracker` and `calibration` are the ones to start with; a reload replaces the loop's own
// copies, never the caller's objects.
LoopSummary run_frame_loop(capture::FrameSource& source, tracking::MarkerTracker& tracker,
                           const model::Calibration& calibration, overlay::Display& display,
                           overlay::Renderer& renderer, const LoopOptions& options,
                           const std::atomic<bool>& stop);

// Why a frame cannot be tracked with this calibration, or an empty string: a frame of
// another size than the calibration's (a driver that substituted a size, a folder of other
// photographs) would give a confident pose at the wrong distance. The message names the
// source, the size delivered and the size calibrated.
std::string frame_size_problem(const cv::Mat& frame, const model::Calibration& calibration,
                               const std::string& source);

// What a frame's tracking offers a recalibration: the pose when it can be aligned with
// (detected, verified, not ambiguous), else why not. `size_problem` is
// frame_size_problem's answer for the frame.
recalibration::Observation recalibration_observation(const tracking::TrackResult& tracked,
                                                     const std::string& size_problem,
                                                     int64_t t_capture_us);

// Writes an RGBA picture (top row first) as PNG through a temporary file and a rename,
// so a viewer or a copy never sees half a picture. Throws ostd::Error naming the file.
void write_png_atomically(const std::filesystem::path& file, const cv::Mat& rgba);

}  // namespace ostd::runtime
