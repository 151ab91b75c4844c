#pragma once
// The objects `ostd run` runs its frame loop with, built from a loaded session in one
// place, so that the soak benchmark measures exactly the daemon and not a copy of it
// that has fallen behind.
#include <memory>
#include <optional>
#include <ostream>

#include "daemon/capture/frame_source.hpp"
#include "daemon/controls/alarm_output.hpp"
#include "daemon/controls/device_controls.hpp"
#include "daemon/exposure/marker_exposure.hpp"
#include "daemon/recalibration/guided_spaam.hpp"
#include "daemon/runtime/calibration_watcher.hpp"
#include "daemon/runtime/drill_guide.hpp"
#include "daemon/runtime/frame_loop.hpp"
#include "daemon/runtime/session.hpp"
#include "daemon/runtime/session_recording.hpp"
#include "daemon/tracking/marker_tracker.hpp"
#include "overlay/display.hpp"
#include "overlay/renderer.hpp"

namespace ostd::runtime {

// Built in this order: the reloader right after the session's load, so that a
// calibration replaced while the camera and the display open is noticed (its first poll
// compares the file with what was loaded); then the buttons and the recalibration,
// camera, tracker, display and renderer.
// Throws ostd::Error naming the device or file that failed.
struct DaemonPipeline {
  DaemonPipeline(const Session& session, std::ostream& log);

  // Ends the session being recorded, if any, and starts a new one of `session` (its
  // session.trainee: a new trainee is a new session); says on `to` where, or why not.
  // Between frame loops only: the loop's frames go to `recording`.
  void start_recording(const Session& session, std::ostream& to);

  std::optional<capture::SimTool> sim_tool;  // what the simulated camera renders of the tool

  CalibrationReloader reloader;
  controls::DeviceControls devices;  // buttons and brightness
  // The guided recalibration: its result goes through the store of the configured
  // calibration file, which `reloader` then takes into use.
  recalibration::StoreSink calibration_store;
  recalibration::GuidedSpaam recalibrator;
  exposure::ExposureLoop exposure;  // set on every camera the source opens
  std::unique_ptr<capture::FrameSource> source;
  tracking::MarkerTracker tracker;
  std::unique_ptr<overlay::Display> display;
  overlay::Renderer renderer;
  // This generation's training session (a new config or case is a new session); null
  // when not recorded ([session], daemon/runtime/session_recording.hpp).
  std::unique_ptr<SessionRecording> recording;
  // The handpiece's tip and the figures against the plan; none without a [tool].
  std::optional<DrillGuide> drill_guide;
  // The nerve alarm's buzzer ([alarm] line); null without one or without a plan to guide.
  std::unique_ptr<controls::AlarmOutput> alarm;
  std::ostream& log;
};

// The loop options of the session's config ([run], [display], [filter], camera.fps),
// with the pipeline's reloader and status lines to `status`.
LoopOptions loop_options(const config::Config& cfg, DaemonPipeline& pipeline, std::ostream* status);

}  // namespace ostd::runtime
