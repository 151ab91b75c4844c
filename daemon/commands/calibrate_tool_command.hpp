#pragma once
// `ostd calibrate tool --input SOURCE`: the handpiece's pivot calibration. The bur's tip
// is held in a divot while the handpiece is swung; every frame in which the tool (and,
// best, the jaw) is tracked gives one pose, and the least-squares pivot
// (daemon/model/pivot_solver.hpp) gives the tip in the tool frame with its RMS residual.
// The poses are taken in the case frame when the jaw is in view, so that the head may
// move; in the camera frame otherwise. A refused fit writes nothing. The result goes to
// [tool] calibration through the calibration store (history kept).
#include <filesystem>
#include <ostream>
#include <string>

namespace CLI {
class App;
}

namespace ostd::commands {

struct CalibrateToolArgs {
  std::filesystem::path config;
  std::string input;          // frame source URI, over camera.source
  int frames = 0;             // 0: until the source ends
  std::filesystem::path out;  // "" = tool.calibration
};

// 0: calibrated and written; 1: refused or failed (the reason on `err`).
int calibrate_tool(const CalibrateToolArgs& args, std::ostream& out, std::ostream& err);

// Registers `tool` under `calibrate`; it sets `status` as the other calibrate commands do.
void add_calibrate_tool_command(CLI::App& calibrate, int& status);

}  // namespace ostd::commands
