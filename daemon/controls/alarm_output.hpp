#pragma once
// The nerve alarm's buzzer (issue 13) on a GPIO output line, through the GPIO character
// device and libgpiod 2: the line of [alarm] found as a button's is (by name on any chip,
// or CHIP:OFFSET; controls::find_line), requested as an output that starts inactive, and
// driven active while the alarm is on. What decides the alarm is guidance::NerveAlarm;
// this only sounds it.
#include <memory>
#include <ostream>
#include <string>

#include "daemon/config/config.hpp"

namespace ostd::controls {

class AlarmOutput {
 public:
  // Requests config.line as an output, inactive (config.active_low: active is low).
  // Throws ostd::Error naming alarm.line when the line is not there, busy or not ours to
  // have; an empty line is a usage error (see open_alarm_output).
  explicit AlarmOutput(const config::AlarmConfig& config);
  // Drives the line inactive and releases it: a daemon that stops never leaves the
  // buzzer sounding.
  ~AlarmOutput();
  AlarmOutput(const AlarmOutput&) = delete;
  AlarmOutput& operator=(const AlarmOutput&) = delete;

  // The buzzer on or off; writes the line only on a change, so calling it every frame
  // costs nothing. Throws ostd::Error if the kernel refuses the value.
  void set(bool on);
  bool on() const { return on_; }
  std::string describe() const;  // "alarm.line = BUZZER (gpiochip0:3, ostd-buttons)"

 private:
  struct Request;
  std::unique_ptr<Request> request_;
  bool on_ = false;
};

// The configured buzzer, or null when alarm.line is "" or the line cannot be had; the
// latter is logged ("ostd: alarm.line: ...; the nerve alarm is on the display only"),
// since the overlay and its alarm must go on without a buzzer.
std::unique_ptr<AlarmOutput> open_alarm_output(const config::AlarmConfig& config,
                                               std::ostream& log);

}  // namespace ostd::controls
