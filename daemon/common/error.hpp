#pragma once
// One error type for the daemon's layers above the hardware: every message names the
// file, device or value that was wrong and what was expected, so that the journal alone
// tells an engineer what to fix.
#include <stdexcept>
#include <string>

namespace ostd {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace ostd
