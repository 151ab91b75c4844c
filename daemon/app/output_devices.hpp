#pragma once
// Opens the configured camera and display, checked against the calibration they
// must match: intrinsics only hold at the resolution they were measured at, and the
// calibrated projection maps into one display's pixels.
#include <memory>

#include "daemon/capture/frame_source.hpp"
#include "daemon/config/config.hpp"
#include "daemon/model/calibration.hpp"
#include "overlay/display.hpp"

namespace ostd::app {

std::unique_ptr<capture::FrameSource> open_camera(const config::Config& cfg,
                                                  const model::Calibration& calibration);

std::unique_ptr<overlay::Display> open_display(const config::DisplayConfig& display,
                                               const model::Calibration& calibration);

}  // namespace ostd::app
