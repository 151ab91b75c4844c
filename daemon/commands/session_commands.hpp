#pragma once
// `ostd replay SESSION` and `ostd report SESSION`: a recorded training session (see
// daemon/sessions/) drawn again and reported on. Both take the case and the calibration
// from the configuration, the calibration the session was recorded with when the store
// still has it.

namespace CLI {
class App;
}

namespace ostd::commands {

// Registers `replay` on `app`; it runs from its CLI11 callback during app.parse() and sets
// `status` (0 success, 1 a problem, the message on stderr). `status` must outlive the parse.
void add_session_commands(CLI::App& app, int& status);

}  // namespace ostd::commands
