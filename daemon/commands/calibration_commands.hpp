#pragma once
// `ostd calibration list | show | rollback`: the calibration store (see
// daemon/calibration/calibration_store.hpp) from the command line. The store is the folder
// of the calibration file that the configuration names.

namespace CLI {
class App;
}

namespace ostd::commands {

// Registers `calibration` and its subcommands `list`, `show [ID]` and
// `rollback ID|previous`, each with `--config FILE`, on `app`. They run from their CLI11
// callbacks during app.parse() and set `status`: 0 success, 1 a problem with the store or
// the configuration (the message is on stderr). `status` must outlive the parse and is
// left alone when no calibration subcommand is given.
void add_calibration_commands(CLI::App& app, int& status);

}  // namespace ostd::commands
