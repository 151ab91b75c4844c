#include "daemon/runtime/output_devices.hpp"

#include <string>

#include "daemon/capture/reconnecting_source.hpp"
#include "daemon/common/error.hpp"

namespace ostd::runtime {

namespace {

void check_resolution(const config::Config& cfg, const model::Calibration& calibration) {
  if (cfg.camera.width != calibration.image_width ||
      cfg.camera.height != calibration.image_height) {
    throw Error(cfg.file.string() + ": camera.width × camera.height is " +
                std::to_string(cfg.camera.width) + "×" + std::to_string(cfg.camera.height) +
                " but the calibration " + cfg.calibration_file.string() + " was made at " +
                std::to_string(calibration.image_width) + "×" +
                std::to_string(calibration.image_height) +
                "; recalibrate the camera or set the resolution it was calibrated at");
  }
}

}  // namespace

std::unique_ptr<capture::FrameSource> open_camera(const config::Config& cfg,
                                                  const model::Calibration& calibration,
                                                  const std::vector<config::LayoutMarker>& layout,
                                                  const capture::SimTool* tool) {
  check_resolution(cfg, calibration);
  return capture::open_source(cfg.camera.source, cfg.camera, cfg.sim, cfg.tracking, layout, tool);
}

std::unique_ptr<capture::FrameSource> open_daemon_camera(
    const config::Config& cfg, const model::Calibration& calibration,
    const std::vector<config::LayoutMarker>& layout, std::ostream& log,
    const std::function<void(capture::FrameSource&)>& on_open, const capture::SimTool* tool) {
  check_resolution(cfg, calibration);
  capture::ReconnectOptions options;
  options.attempts = cfg.recovery.attempts;
  options.first_interval_s = cfg.recovery.interval_s[0];
  options.max_interval_s = cfg.recovery.interval_s[1];
  options.frame_timeout_ms = cfg.recovery.timeout_ms;
  return capture::open_recovering_source(cfg.camera.source, cfg.camera, cfg.sim, cfg.tracking,
                                         layout, options, log, on_open, tool);
}

std::unique_ptr<overlay::Display> open_display(const config::DisplayConfig& display,
                                               const model::Calibration& calibration) {
  if (display.backend == "offscreen") {
    return overlay::open_offscreen_display(calibration.display_width, calibration.display_height);
  }
  if (display.backend == "drm") {
    return overlay::open_drm_display(
        {display.drm_driver, display.drm_connector, display.drm_refresh_hz},
        calibration.display_width, calibration.display_height);
  }
  throw Error("display.backend: \"" + display.backend +
              "\" is not available (expected offscreen or drm)");
}

}  // namespace ostd::runtime
