#include "daemon/runtime/daemon_pipeline.hpp"

#include "daemon/calibration/calibration_store.hpp"
#include "daemon/common/clock.hpp"
#include "daemon/runtime/output_devices.hpp"
#include "daemon/runtime/service_runtime.hpp"

namespace ostd::runtime {
namespace {

// The store's id of the calibration in force at `file` ("current" when the store cannot
// be listed: the session still records).
std::string current_calibration_id(const std::filesystem::path& file, const char* suffix) {
  try {
    const calibration::CalibrationStore store(file, calibration::CalibrationStore::kDefaultKeep,
                                              suffix);
    for (const calibration::StoreEntry& e : store.list().history)
      if (e.current) return e.id;
  } catch (const std::exception&) {
  }
  return "current";
}

// The session file's facts of this generation: the files it runs on and their versions.
sessions::SessionInfo session_info(const Session& session) {
  const model::Calibration& c = session.calibration;
  sessions::SessionInfo info = {
      {std::string(sessions::kInfoConfigFile), session.config.file.string()},
      {std::string(sessions::kInfoConfigVersion), file_version(session.config.file)},
      {std::string(sessions::kInfoCaseFile), session.case_description.file.string()},
      {std::string(sessions::kInfoCaseName), session.case_description.name},
      {std::string(sessions::kInfoCaseVersion), file_version(session.case_description.file)},
      {std::string(sessions::kInfoCalibrationFile), session.config.calibration_file.string()},
      {std::string(sessions::kInfoCalibrationId),
       current_calibration_id(session.config.calibration_file, ".yaml")},
      {std::string(sessions::kInfoDisplaySize),
       std::to_string(c.display_width) + "x" + std::to_string(c.display_height)},
  };
  if (session.tool) {
    info.emplace_back(std::string(sessions::kInfoToolFile), session.config.tool.file.string());
    info.emplace_back(std::string(sessions::kInfoToolCalibrationId),
                      session.tool_calibration
                          ? current_calibration_id(session.config.tool.calibration, ".toml")
                          : std::string("none"));
  }
  return info;
}

}  // namespace

DaemonPipeline::DaemonPipeline(const Session& session, std::ostream& log)
    : sim_tool(session.simulated_tool()),
      reloader(session.config.calibration_file, session.config.tracking, log,
               session.case_description.markers, session.tool_markers()),
      devices(session.config, log),
      calibration_store(session.config.calibration_file),
      recalibrator(session.config.recalibration, session.calibration.display_width,
                   session.calibration.display_height, calibration_store, log),
      exposure(session.config.exposure, exposure::marker_cells(session.config.tracking.dictionary),
               log),
      source(open_daemon_camera(
          session.config, session.calibration, session.case_description.markers, log,
          [this](capture::FrameSource& s) { exposure.on_open(s); },
          sim_tool ? &*sim_tool : nullptr)),
      tracker(session.config.tracking, session.calibration.camera, session.calibration.distortion,
              tracking::tracker_options(session.config.tracking), session.case_description.markers,
              session.tool_markers()),
      display(open_display(session.config.display, session.calibration)),
      renderer(*display, session.scene, session.volume),
      log(log) {
  if (!session.volume_summary.empty()) log << "ostd: " << session.volume_summary << std::endl;
  start_recording(session, log);
  drill_guide = make_drill_guide(session, log);
  if (drill_guide && drill_guide->plan() != nullptr)
    alarm = controls::open_alarm_output(session.config.alarm, log);
}

void DaemonPipeline::start_recording(const Session& session, std::ostream& to) {
  recording.reset();  // the session being recorded ends first: its file is complete
  recording = SessionRecording::start(session.config.session, session_info(session), to);
}

LoopOptions loop_options(const config::Config& cfg, DaemonPipeline& pipeline,
                         std::ostream* status) {
  LoopOptions options;
  options.frames = cfg.run.frames;
  options.status_interval_s = cfg.run.status_interval_s;
  options.pace_fps = cfg.camera.fps;
  options.png = cfg.display.png;
  options.png_every = cfg.display.png_every;
  options.brightness = cfg.display.brightness;
  options.filter = cfg.filter;
  options.status = status;
  options.calibration_reloader = &pipeline.reloader;
  // The rest of a frame (capture, tracking, the meshes) takes a few ms: the scan may take
  // 70 % of the camera's frame period.
  options.scan_budget_us = 0.7e6 / cfg.camera.fps;
  options.poll_devices = [&pipeline] {
    const int64_t now = monotonic_us();
    const double intensity = pipeline.devices.poll(now);
    for (const controls::PressKind press : pipeline.devices.take_recalibrate_presses())
      pipeline.recalibrator.button(press);
    for (std::string& press : pipeline.devices.take_presses())
      if (pipeline.recording) pipeline.recording->event(now, "press", std::move(press));
    return intensity;
  };
  options.recalibration_guide = &pipeline.recalibrator;
  if (pipeline.drill_guide) options.drill_guide = &*pipeline.drill_guide;
  options.after_tracking = [&pipeline](const capture::Frame& frame,
                                       const tracking::TrackResult& tracked,
                                       capture::FrameSource& source) {
    pipeline.exposure.update(frame, tracked, source);
  };
  options.on_frame = [&pipeline](const sessions::FrameSample& sample,
                                 const capture::Frame* camera) {
    if (pipeline.recording)
      pipeline.recording->frame(sample, camera != nullptr ? camera->gray : cv::Mat());
    // The buzzer follows the alarm as the picture just shown has it.
    if (pipeline.alarm) {
      try {
        pipeline.alarm->set(pipeline.drill_guide->alarm_active());
      } catch (const std::exception& e) {
        pipeline.log << "ostd: alarm: " << e.what() << "; the nerve alarm is on the display only"
                     << std::endl;
        pipeline.alarm.reset();
      }
    }
  };
  options.on_event = [&pipeline](const sessions::SessionEvent& event) {
    if (pipeline.recording) pipeline.recording->event(event.t_us, event.kind, event.detail);
  };
  return options;
}

}  // namespace ostd::runtime
