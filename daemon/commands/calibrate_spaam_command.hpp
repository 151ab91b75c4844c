#pragma once
// `ostd calibrate spaam`: the display projection for a human eye from SPAAM alignments
// (daemon/model/spaam_solver.hpp), stored as the calibration's P_display_cam, which the
// overlay uses in place of K_c M' of Eq. 11.

namespace CLI {
class App;
}

namespace ostd::commands {

// Registers `spaam` under `calibrate`. It runs from its CLI11 callback during parse() and
// sets `status`: 0 success, 1 a problem with the points, the files or the result (the
// message on stderr). `status` must outlive the parse and is left alone when `spaam` is
// not given.
void add_calibrate_spaam_command(CLI::App& calibrate, int& status);

}  // namespace ostd::commands
