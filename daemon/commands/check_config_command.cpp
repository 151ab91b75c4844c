#include <iostream>

#include "daemon/commands/commands.hpp"
#include "daemon/runtime/session.hpp"

namespace ostd::commands {

// Exactly the checks run, render and track make (check_session), with the configured
// calibration itself: the daemon would fall back to the store's last good one, but a
// config whose calibration file is refused is not a valid one.
int check_config_command(const std::filesystem::path& file) {
  const runtime::SessionCheck checked =
      runtime::check_session(file, {}, runtime::CalibrationChoice::kExactly);
  for (const config::Diagnostic& d : checked.problems) std::cout << d.to_string() << '\n';
  std::cout.flush();
  return checked.problems.empty() ? 0 : 1;
}

}  // namespace ostd::commands
