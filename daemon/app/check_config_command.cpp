#include <iostream>

#include "daemon/app/commands.hpp"
#include "daemon/app/session.hpp"

namespace ostd::app {

// Exactly the checks run, render and track make (check_session), with the configured
// calibration itself: the daemon would fall back to the store's last good one, but a
// config whose calibration file is refused is not a valid one.
int check_config_command(const std::filesystem::path& file) {
  const SessionCheck checked = check_session(file, {}, CalibrationChoice::kExactly);
  for (const config::Diagnostic& d : checked.problems) std::cout << d.to_string() << '\n';
  std::cout.flush();
  return checked.problems.empty() ? 0 : 1;
}

}  // namespace ostd::app
