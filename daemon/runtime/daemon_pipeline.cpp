#include "daemon/runtime/daemon_pipeline.hpp"

#include "daemon/common/clock.hpp"
#include "daemon/runtime/output_devices.hpp"

namespace ostd::runtime {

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
      renderer(*display, session.scene, session.volume) {
  if (!session.volume_summary.empty()) log << "ostd: " << session.volume_summary << std::endl;
  if (session.tool) {
    log << "ostd: tool \"" << session.tool->name << "\" (" << session.tool->markers.size()
        << " marker(s)), ";
    if (session.tool_calibration) {
      const config::ToolCalibration& c = *session.tool_calibration;
      tool_tip = ToolTip{Eigen::Vector3d(c.tip_mm[0], c.tip_mm[1], c.tip_mm[2]),
                         Eigen::Vector3d(c.axis[0], c.axis[1], c.axis[2]).normalized()};
      log << "tip calibrated " << c.date << " (RMS " << c.rms_mm << " mm)" << std::endl;
    } else {
      log << "tip not calibrated (ostd calibrate tool)" << std::endl;
    }
  }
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
  options.tool_tip = pipeline.tool_tip;
  options.after_tracking = [&pipeline](const capture::Frame& frame,
                                       const tracking::TrackResult& tracked,
                                       capture::FrameSource& source) {
    pipeline.exposure.update(frame, tracked, source);
  };
  return options;
}

}  // namespace ostd::runtime
