#pragma once
// The frame loop's status line (one a second on stderr, see daemon/runtime/frame_loop.cpp) read
// back into numbers, so that the journal gets them as fields and the control socket can
// answer with them, from the one place the loop reports them.
#include <optional>
#include <string>

namespace ostd::service {

struct StatusReport {
  double fps = 0.0;
  std::string tracking_state;  // "tracking", "low confidence", "lost", …
  unsigned long long tracked = 0, frames = 0;
  double latency_p50_ms = 0.0, latency_p99_ms = 0.0;
  unsigned long long dropped = 0;
  std::string line;  // the line as the loop printed it
};

// std::nullopt for any other line (start-up, reload and summary lines).
std::optional<StatusReport> parse_status_line(const std::string& line);

}  // namespace ostd::service
