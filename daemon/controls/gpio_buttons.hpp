#pragma once
// The box's buttons on GPIO lines, through the kernel's GPIO character device and
// libgpiod 2: each line requested as an input with both edges, the configured bias and
// the kernel's debounce, its edge events read with their CLOCK_MONOTONIC timestamps and
// told apart into short and long presses (PressDetector). Lines are found by name on any
// chip, or as CHIP:OFFSET, never by a chip number alone, which moves between boards.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "daemon/config/config.hpp"
#include "daemon/controls/press_detector.hpp"

namespace ostd::controls {

struct ButtonPress {
  int button = 0;  // index into the lines given to GpioButtons
  PressKind kind = PressKind::kShort;
  int64_t t_us = 0;
};

// Where a line is: the chip's device and the line's offset on it.
struct LineAddress {
  std::string chip;  // e.g. /dev/gpiochip0
  unsigned offset = 0;
  std::string chip_label;
};

// Finds a line given as a name ("BRIGHTNESS_UP", searched on every /dev/gpiochip*) or as
// "CHIP:OFFSET" (CHIP a name like gpiochip0, a /dev path, or a chip's label). Throws
// ostd::Error naming `key` and what was searched.
LineAddress find_line(const std::string& spec, const std::string& key);

class GpioButtons {
 public:
  struct Line {
    std::string key;   // e.g. "buttons.brightness_up", for messages
    std::string spec;  // as configured
  };
  // Requests every line; throws ostd::Error naming the key of a line that cannot be had
  // (not found, busy, no permission).
  GpioButtons(const std::vector<Line>& lines, const config::ButtonsConfig& config);
  ~GpioButtons();
  GpioButtons(const GpioButtons&) = delete;
  GpioButtons& operator=(const GpioButtons&) = delete;

  // Reads the edges that arrived (never blocks) and returns the presses recognised by
  // now_us (CLOCK_MONOTONIC), in order.
  std::vector<ButtonPress> poll(int64_t now_us);
  // One pollable descriptor per chip, for a caller that wants to sleep on them.
  std::vector<int> fds() const;
  std::string describe() const;  // "buttons.recalibrate = RECAL (gpiochip0:2), ..."

 private:
  struct Request;
  std::vector<std::unique_ptr<Request>> requests_;  // one per chip
  struct Button {
    std::string key;
    LineAddress address;
    size_t request = 0;
    PressDetector detector;
  };
  std::vector<Button> buttons_;
};

}  // namespace ostd::controls
