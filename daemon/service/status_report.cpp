#include "daemon/service/status_report.hpp"

#include <regex>

namespace ostd::service {

std::optional<StatusReport> parse_status_line(const std::string& line) {
  // "ostd: 30.0 fps | tracking 30/30 (…) | latency p50 1.2 ms p99 3.4 ms | … | dropped 0"
  static const std::regex head(R"(^ostd: ([0-9.]+) fps \| ([a-z ]+?) ([0-9]+)/([0-9]+))");
  static const std::regex latency(R"(latency p50 ([0-9.]+) ms p99 ([0-9.]+) ms)");
  static const std::regex dropped(R"(dropped ([0-9]+))");
  std::smatch h;
  std::smatch l;
  if (!std::regex_search(line, h, head) || !std::regex_search(line, l, latency)) return {};
  StatusReport r;
  r.fps = std::stod(h[1]);
  r.tracking_state = h[2];
  r.tracked = std::stoull(h[3]);
  r.frames = std::stoull(h[4]);
  r.latency_p50_ms = std::stod(l[1]);
  r.latency_p99_ms = std::stod(l[2]);
  if (std::smatch d; std::regex_search(line, d, dropped)) r.dropped = std::stoull(d[1]);
  r.line = line;
  return r;
}

}  // namespace ostd::service
