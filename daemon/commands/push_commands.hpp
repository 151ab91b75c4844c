#pragma once
// `ostd push HOST FILE|DIR…`, `ostd push --rollback HOST` (on the laptop) and
// `ostd receive` (what push runs on the box over SSH). See daemon/push/.
#include <CLI/CLI.hpp>

namespace ostd::commands {

// Registers `push` and `receive` on `app`; their callbacks set `status`.
void add_push_commands(CLI::App& app, int& status);

}  // namespace ostd::commands
