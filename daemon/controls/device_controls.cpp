#include "daemon/controls/device_controls.hpp"

#include <tuple>

#include "daemon/common/error.hpp"

namespace ostd::controls {

DeviceControls::DeviceControls(const config::Config& config, std::ostream& log)
    : log_(log), brightness_(config.brightness, config.display.brightness, log) {
  std::vector<GpioButtons::Line> lines;
  const config::ButtonsConfig& b = config.buttons;
  for (const auto& [spec, key, action] :
       {std::tuple{b.brightness_up, "buttons.brightness_up", Action::kBrightnessUp},
        std::tuple{b.brightness_down, "buttons.brightness_down", Action::kBrightnessDown},
        std::tuple{b.recalibrate, "buttons.recalibrate", Action::kRecalibrate}}) {
    if (spec.empty()) continue;
    lines.push_back({key, spec});
    actions_.push_back(action);
  }
  if (lines.empty()) return;
  try {
    buttons_ = std::make_unique<GpioButtons>(lines, b);
  } catch (const Error& e) {
    log_ << "ostd: buttons: " << e.what() << "; running without buttons" << std::endl;
    actions_.clear();
  }
}

double DeviceControls::poll(int64_t now_us) {
  if (buttons_) {
    for (const ButtonPress& press : buttons_->poll(now_us)) {
      const char* kind = press.kind == PressKind::kLong ? "long" : "short";
      switch (actions_[static_cast<size_t>(press.button)]) {
        case Action::kBrightnessUp:
        case Action::kBrightnessDown: {
          const bool up = actions_[static_cast<size_t>(press.button)] == Action::kBrightnessUp;
          brightness_.step(up ? 1 : -1);
          presses_.push_back(std::string("brightness ") + (up ? "up" : "down") + " (" + kind +
                             " press): " + brightness_.describe());
          log_ << "ostd: button " << presses_.back() << std::endl;
          break;
        }
        case Action::kRecalibrate:
          recalibrate_presses_.push_back(press.kind);
          presses_.push_back(std::string("recalibrate (") + kind + " press)");
          log_ << "ostd: button " << presses_.back() << std::endl;
          break;
      }
    }
  }
  return brightness_.overlay_intensity();
}

std::vector<PressKind> DeviceControls::take_recalibrate_presses() {
  std::vector<PressKind> presses;
  presses.swap(recalibrate_presses_);
  return presses;
}

std::vector<std::string> DeviceControls::take_presses() {
  std::vector<std::string> presses;
  presses.swap(presses_);
  return presses;
}

std::string DeviceControls::describe() const {
  return brightness_.describe() + "; " + (buttons_ ? buttons_->describe() : "no buttons");
}

}  // namespace ostd::controls
