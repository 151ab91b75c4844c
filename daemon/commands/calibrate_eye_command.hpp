#pragma once
// `ostd calibrate eye`: the paper's geometry calibration (section 4.3). From pairs of
// simultaneous views of a marker or checkerboard by the tracking camera and by the
// virtual-eye camera behind the optics, T_eye_cam by Eq. 6–7 over all pairs (robustly
// combined, daemon/model/eye_camera_solver.hpp) and the scale factor of Eq. 8, written as
// the complete calibration Eq. 11 uses.

namespace CLI {
class App;
}

namespace ostd::commands {

// Registers `eye` under `calibrate`. It runs from its CLI11 callback during parse() and
// sets `status`: 0 success, 1 a problem with the views, the files or the result (the
// message on stderr). Neither or both of --board and --marker is a CLI::ParseError.
// `status` must outlive the parse and is left alone when `eye` is not given.
void add_calibrate_eye_command(CLI::App& calibrate, int& status);

}  // namespace ostd::commands
