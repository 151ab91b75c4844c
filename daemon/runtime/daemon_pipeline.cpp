#include "daemon/runtime/daemon_pipeline.hpp"

#include "daemon/calibration/calibration_store.hpp"
#include "daemon/common/clock.hpp"
#include "daemon/runtime/output_devices.hpp"
#include "daemon/runtime/service_runtime.hpp"

namespace ostd::runtime {
namespace {

// The session file's facts of this generation: the files it runs on and their versions.
sessions::SessionInfo session_info(const Session& session) {
  std::string calibration_id = "current";
  try {
    const calibration::CalibrationStore store(session.config.calibration_file);
    for (const calibration::StoreEntry& e : store.list().history)
      if (e.current) {
        calibration_id = e.id;
        break;
      }
  } catch (const std::exception&) {
    // A store that cannot be listed leaves the id as "current": the session still records.
  }
  const model::Calibration& c = session.calibration;
  return {
      {std::string(sessions::kInfoConfigFile), session.config.file.string()},
      {std::string(sessions::kInfoConfigVersion), file_version(session.config.file)},
      {std::string(sessions::kInfoCaseFile), session.case_description.file.string()},
      {std::string(sessions::kInfoCaseName), session.case_description.name},
      {std::string(sessions::kInfoCaseVersion), file_version(session.case_description.file)},
      {std::string(sessions::kInfoCalibrationFile), session.config.calibration_file.string()},
      {std::string(sessions::kInfoCalibrationId), calibration_id},
      {std::string(sessions::kInfoDisplaySize),
       std::to_string(c.display_width) + "x" + std::to_string(c.display_height)},
  };
}

}  // namespace

DaemonPipeline::DaemonPipeline(const Session& session, std::ostream& log)
    : reloader(session.config.calibration_file, session.config.tracking, log,
               session.case_description.markers),
      devices(session.config, log),
      calibration_store(session.config.calibration_file),
      recalibrator(session.config.recalibration, session.calibration.display_width,
                   session.calibration.display_height, calibration_store, log),
      exposure(session.config.exposure, exposure::marker_cells(session.config.tracking.dictionary),
               log),
      source(open_daemon_camera(session.config, session.calibration,
                                session.case_description.markers, log,
                                [this](capture::FrameSource& s) { exposure.on_open(s); })),
      tracker(session.config.tracking, session.calibration.camera, session.calibration.distortion,
              tracking::tracker_options(session.config.tracking), session.case_description.markers),
      display(open_display(session.config.display, session.calibration)),
      renderer(*display, session.scene, session.volume) {
  if (!session.volume_summary.empty()) log << "ostd: " << session.volume_summary << std::endl;
  recording = SessionRecording::start(session.config.session, session_info(session), log);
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
    const double intensity = pipeline.devices.poll(monotonic_us());
    for (const controls::PressKind press : pipeline.devices.take_recalibrate_presses())
      pipeline.recalibrator.button(press);
    return intensity;
  };
  options.recalibration_guide = &pipeline.recalibrator;
  options.after_tracking = [&pipeline](const capture::Frame& frame,
                                       const tracking::TrackResult& tracked,
                                       capture::FrameSource& source) {
    pipeline.exposure.update(frame, tracked, source);
  };
  if (pipeline.recording) {
    options.on_frame = [&pipeline](const sessions::FrameSample& sample,
                                   const capture::Frame* camera) {
      pipeline.recording->frame(sample, camera != nullptr ? camera->gray : cv::Mat());
    };
  }
  return options;
}

}  // namespace ostd::runtime
