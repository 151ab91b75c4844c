#pragma once
// `ostd bench accuracy` and `ostd bench tracking`: the figures of issue 4 (the paper's
// section 5.4 error experiment on the simulated camera, and the tracking speed against
// OpenCV's default ArUco pipeline and AprilTag 3).
#include <CLI/CLI.hpp>

namespace ostd::commands {

// Registers `bench` with its subcommands (accuracy, tracking, soak) on `app`; the one that runs
// sets `status` to its exit status (0 success, 1 a problem with the input).
void add_bench_commands(CLI::App& app, int& status);

}  // namespace ostd::commands
