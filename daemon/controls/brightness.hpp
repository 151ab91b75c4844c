#pragma once
// The microdisplay's brightness in steps. Where the board has a backlight device (the
// kernel's backlight class, /sys/class/backlight/NAME) or a PWM channel on the
// illumination's dimming input (the kernel's PWM class, /sys/class/pwm/pwmchipN/pwmM)
// the level sets its brightness or duty cycle and the overlay is drawn at full
// intensity; elsewhere the overlay's intensity is the brightness. The level is kept in the state
// folder, so the wearer's choice survives a restart and a power cut (written to a temporary file,
// flushed and renamed).
#include <filesystem>
#include <optional>
#include <ostream>
#include <string>

#include "daemon/config/config.hpp"

namespace ostd::controls {

class Brightness {
 public:
  // `initial_share` (display.brightness, 0..1) is the start when no level was kept.
  // `backlight_class` and `pwm_class` are where backlight devices and PWM controllers are
  // (the kernel's, unless a test says). Throws ostd::Error when brightness.backlight or
  // brightness.pwm names a device or channel that is not there (listing those that are),
  // or when the PWM channel refuses brightness.pwm_period_ns.
  Brightness(const config::BrightnessConfig& config, double initial_share, std::ostream& log,
             const std::filesystem::path& backlight_class = "/sys/class/backlight",
             const std::filesystem::path& pwm_class = "/sys/class/pwm");

  int level() const { return level_; }  // 0..steps; 0 (off) only by set_level()
  int steps() const { return steps_; }
  // What is lit, 0..1 (of the backlight or PWM where there is one, else of the overlay).
  double share() const { return share_; }
  // One step up (+1) or down (-1), within 1..steps: a button never turns the overlay
  // off. Applied and kept at once.
  void step(int delta);
  // A level of 0..steps, from the control socket (ostdctl brightness); 0 is off.
  // Applied and kept at once.
  void set_level(int level);
  // What the overlay is drawn with: level/steps without a backlight or PWM, 1 with one.
  double overlay_intensity() const;
  // The backlight device in use, if any (e.g. /sys/class/backlight/arcxcnn_bl).
  const std::optional<std::filesystem::path>& backlight() const { return backlight_; }
  // The PWM channel in use, if any (e.g. /sys/class/pwm/pwmchip0/pwm3).
  const std::optional<std::filesystem::path>& pwm() const { return pwm_; }
  std::string describe() const;

 private:
  void apply();
  void save() const;
  void open_pwm(const config::BrightnessConfig& config, const std::filesystem::path& pwm_class);

  int steps_;
  int level_ = 1;  // 0 only when set to off over the control socket
  // What is lit: display.brightness exactly as configured until a level is kept or a
  // button changes it, then level/steps.
  double share_ = 1.0;
  std::ostream& log_;
  std::optional<std::filesystem::path> backlight_;
  long max_brightness_ = 0;
  std::optional<std::filesystem::path> pwm_;  // the channel's folder
  int64_t pwm_period_ns_ = 0;
  std::optional<std::filesystem::path> state_file_;
};

}  // namespace ostd::controls
