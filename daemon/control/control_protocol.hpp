#pragma once
// The control socket's protocol: one request line of JSON, one reply line of JSON, then
// the connection closes. Small enough to type with `socat`, and `ostdctl` speaks it:
//   {"cmd":"status"}                      → {"ok":true,"status":{…}}
//   {"cmd":"brightness","step":1|-1}      → {"ok":true,"brightness":0.6}
//   {"cmd":"brightness","value":0.4}      → {"ok":true,"brightness":0.4}
//   {"cmd":"reload"}                      → {"ok":true,"config":"…"} or {"ok":false,"error":"…"}
//   {"cmd":"recalibrate"}                 → {"ok":true,"message":"recalibration started: …"}
//   {"cmd":"recalibrate","action":"start"|"confirm"|"cancel"}  → {"ok":…,"message"|"error":…}
//   {"cmd":"trainee","name":"Ida"}        → {"ok":true,"message":"recording to …"}
// Anything else gets {"ok":false,"error":"<what was wrong>"}; a bad request never
// disturbs the daemon.
#include <string>

#include <nlohmann/json.hpp>

namespace ostd::control {

// What the daemon does for each request. Called from the control server's thread; an
// implementation takes care of handing work to the frame loop. Each returns the reply's
// body: {"ok":true,…} or {"ok":false,"error":…}.
class ControlHandler {
 public:
  virtual ~ControlHandler() = default;
  virtual nlohmann::json status() = 0;
  virtual nlohmann::json set_brightness(double value) = 0;  // 0..1, already checked
  virtual nlohmann::json step_brightness(int steps) = 0;
  virtual nlohmann::json reload() = 0;
  // The guided recalibration: "start", "confirm" (the target in view, as a short press
  // of the button) or "cancel" (already checked to be one of them).
  virtual nlohmann::json recalibrate(const std::string& action) = 0;
  // Who trains from now on: the session being recorded ends and a new one starts with
  // this trainee (1 to kMaxTraineeBytes printable characters, already checked).
  virtual nlohmann::json set_trainee(const std::string& name) = 0;
};

// The longest trainee name or id taken.
constexpr std::size_t kMaxTraineeBytes = 64;

// Longest request line taken; a longer one is refused unread.
constexpr std::size_t kMaxRequestBytes = 4096;

nlohmann::json error_reply(const std::string& message);

// Parses and checks one request line and dispatches it; never throws.
std::string handle_request_line(const std::string& line, ControlHandler& handler);

}  // namespace ostd::control
