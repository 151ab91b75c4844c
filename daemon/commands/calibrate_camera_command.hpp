#pragma once
// `ostd calibrate camera`: the tracking camera's intrinsics and lens distortion from views
// of a checkerboard or ChArUco board (Zhang's method, daemon/calibration/
// camera_calibration.hpp), or imported from OpenCV's or ROS's tools, written into a
// calibration file whose eye/display part comes from --base.

namespace CLI {
class App;
}

namespace ostd::commands {

// Registers `camera` under `calibrate` (the `ostd calibrate` subcommand). It runs from its
// CLI11 callback during parse() and sets `status`: 0 success, 1 a problem with the views,
// the files or the result (the message, naming what, is on stderr). A missing input
// (neither --images, --input nor --import, or no --board) is a CLI::ParseError, a usage
// error. `status` must outlive the parse and is left alone when `camera` is not given.
void add_calibrate_camera_command(CLI::App& calibrate, int& status);

}  // namespace ostd::commands
