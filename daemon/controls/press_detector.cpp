#include "daemon/controls/press_detector.hpp"

namespace ostd::controls {

PressDetector::PressDetector(int64_t debounce_us, int64_t long_us)
    : debounce_us_(debounce_us), long_us_(long_us) {}

void PressDetector::reset(bool pressed, int64_t t_us) {
  down_ = pressed;
  down_since_us_ = t_us;
  // A button already held when ostd starts is not a press of this run.
  long_reported_ = pressed;
}

std::optional<Press> PressDetector::tick(int64_t now_us) {
  if (down_ && !long_reported_ && now_us - down_since_us_ >= long_us_) {
    long_reported_ = true;
    return Press{PressKind::kLong, down_since_us_ + long_us_};
  }
  return std::nullopt;
}

std::optional<Press> PressDetector::edge(bool pressed, int64_t t_us) {
  if (pressed) {
    if (down_) return tick(t_us);  // a second press edge: its release was lost
    down_ = true;
    down_since_us_ = t_us;
    long_reported_ = false;
    return std::nullopt;
  }
  if (!down_) return std::nullopt;
  // The long press may have been reached before the release, between two ticks.
  std::optional<Press> long_press = tick(t_us);
  down_ = false;
  if (long_press) return long_press;
  const int64_t held = t_us - down_since_us_;
  if (long_reported_ || held < debounce_us_) return std::nullopt;
  return Press{PressKind::kShort, t_us};
}

}  // namespace ostd::controls
