#include "daemon/runtime/daemon_pipeline.hpp"

#include "daemon/common/clock.hpp"
#include "daemon/runtime/output_devices.hpp"

namespace ostd::runtime {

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
  return options;
}

}  // namespace ostd::runtime
