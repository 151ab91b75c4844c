#include "daemon/app/output_devices.hpp"

#include <string>

#include "daemon/common/error.hpp"

namespace ostd::app {

std::unique_ptr<capture::FrameSource> open_camera(const config::Config& cfg,
                                                  const model::Calibration& calibration,
                                                  const std::vector<config::LayoutMarker>& layout) {
  if (cfg.camera.width != calibration.image_width ||
      cfg.camera.height != calibration.image_height) {
    throw Error(cfg.file.string() + ": camera.width × camera.height is " +
                std::to_string(cfg.camera.width) + "×" + std::to_string(cfg.camera.height) +
                " but the calibration " + cfg.calibration_file.string() + " was made at " +
                std::to_string(calibration.image_width) + "×" +
                std::to_string(calibration.image_height) +
                "; recalibrate the camera or set the resolution it was calibrated at");
  }
  return capture::open_source(cfg.camera.source, cfg.camera, cfg.sim, cfg.tracking, layout);
}

std::unique_ptr<overlay::Display> open_display(const config::DisplayConfig& display,
                                               const model::Calibration& calibration) {
  if (display.backend == "offscreen") {
    return overlay::open_offscreen_display(calibration.display_width, calibration.display_height);
  }
  throw Error("display.backend: \"" + display.backend + "\" is not available (expected offscreen)");
}

}  // namespace ostd::app
