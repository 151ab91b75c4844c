#include "daemon/app/daemon_pipeline.hpp"

#include "daemon/app/output_devices.hpp"

namespace ostd::app {

DaemonPipeline::DaemonPipeline(const Session& session, std::ostream& log)
    : reloader(session.config.calibration_file, session.config.tracking, log,
               session.case_description.markers),
      source(open_camera(session.config, session.calibration, session.case_description.markers)),
      tracker(session.config.tracking, session.calibration.camera, session.calibration.distortion,
              tracking::tracker_options(session.config.tracking), session.case_description.markers),
      display(open_display(session.config.display, session.calibration)),
      renderer(*display, session.scene) {}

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
  return options;
}

}  // namespace ostd::app
