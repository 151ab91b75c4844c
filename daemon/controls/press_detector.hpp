#pragma once
// Short and long presses from one button's edges: the logic apart from the GPIO, so that
// it is tested on exact timestamps. A press held for `long_us` is a long press at that
// moment, without waiting for the release (the wearer sees the recalibration start while
// still holding); a press released sooner is a short one; one shorter than `debounce_us`
// is contact bounce and nothing.
#include <cstdint>
#include <optional>

namespace ostd::controls {

enum class PressKind { kShort, kLong };

struct Press {
  PressKind kind = PressKind::kShort;
  int64_t t_us = 0;  // when it was recognised (release, or when the long time was reached)
};

class PressDetector {
 public:
  PressDetector(int64_t debounce_us, int64_t long_us);

  // The button went to `pressed` at t_us (CLOCK_MONOTONIC). Edges that do not change the
  // state (two presses in a row after a lost release) are taken as the state they say.
  std::optional<Press> edge(bool pressed, int64_t t_us);
  // Time has come to now_us without an edge: a held press may have become long.
  std::optional<Press> tick(int64_t now_us);

  bool held() const { return down_; }
  // Start from a known state (the line's value when it was requested), without a press.
  void reset(bool pressed, int64_t t_us);

 private:
  int64_t debounce_us_;
  int64_t long_us_;
  bool down_ = false;
  int64_t down_since_us_ = 0;
  bool long_reported_ = false;
};

}  // namespace ostd::controls
