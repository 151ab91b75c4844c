#pragma once
// Opens the configured camera and display, checked against the calibration they
// must match: intrinsics only hold at the resolution they were measured at, and the
// calibrated projection maps into one display's pixels.
#include <functional>
#include <memory>
#include <ostream>
#include <vector>

#include "daemon/capture/frame_source.hpp"
#include "daemon/capture/sim_tool.hpp"
#include "daemon/config/case.hpp"
#include "daemon/config/config.hpp"
#include "daemon/model/calibration.hpp"
#include "overlay/display.hpp"

namespace ostd::runtime {

// `layout` (the case's markers) is what the simulated camera shows; empty: one marker.
// `tool`, when given, the simulated camera renders too.
std::unique_ptr<capture::FrameSource> open_camera(
    const config::Config& cfg, const model::Calibration& calibration,
    const std::vector<config::LayoutMarker>& layout = {}, const capture::SimTool* tool = nullptr);

// The daemon's camera: as open_camera(), and a device (v4l2:) that is lost is shown as
// such and opened again ([recovery]); `on_open` is called with every source opened.
std::unique_ptr<capture::FrameSource> open_daemon_camera(
    const config::Config& cfg, const model::Calibration& calibration,
    const std::vector<config::LayoutMarker>& layout, std::ostream& log,
    const std::function<void(capture::FrameSource&)>& on_open,
    const capture::SimTool* tool = nullptr);

std::unique_ptr<overlay::Display> open_display(const config::DisplayConfig& display,
                                               const model::Calibration& calibration);

}  // namespace ostd::runtime
