#pragma once
// The buttons and the brightness together, as the frame loop sees them: once per
// picture poll() reads the presses, acts on them and says how bright to draw. Default
// mapping: a press of brightness_up or brightness_down is one step; the presses of
// recalibrate are handed on (a long one starts or cancels recalibration, a short one
// confirms a target: daemon/recalibration).
#include <cstdint>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include "daemon/config/config.hpp"
#include "daemon/controls/brightness.hpp"
#include "daemon/controls/gpio_buttons.hpp"

namespace ostd::controls {

class DeviceControls {
 public:
  // Buttons that cannot be had (a line not found, no permission) are logged and left out:
  // the overlay must go on without them. A bad brightness.backlight throws ostd::Error.
  DeviceControls(const config::Config& config, std::ostream& log);

  // Handles the presses since the last call; returns the overlay's intensity (0..1).
  double poll(int64_t now_us);
  // The presses of recalibrate since the last call, oldest first.
  std::vector<PressKind> take_recalibrate_presses();
  // Every press since the last call, as the journal told it: "brightness down (short
  // press): brightness 9/10 on …", "recalibrate (long press)"; for the session's events.
  std::vector<std::string> take_presses();

  const Brightness& brightness() const { return brightness_; }
  Brightness& brightness() { return brightness_; }
  bool has_buttons() const { return buttons_ != nullptr; }
  std::string describe() const;

 private:
  enum class Action { kBrightnessUp, kBrightnessDown, kRecalibrate };
  std::ostream& log_;
  Brightness brightness_;
  std::unique_ptr<GpioButtons> buttons_;
  std::vector<Action> actions_;  // per button of buttons_
  std::vector<PressKind> recalibrate_presses_;
  std::vector<std::string> presses_;
};

}  // namespace ostd::controls
