#pragma once
// The daemon's side of systemd's service protocol (sd_notify(3)): READY=1 once the first
// picture is on the display, WATCHDOG=1 from the frame loop so that a loop that hangs is
// killed and restarted, RELOADING=1/READY=1 around a reload, STOPPING=1 at the end, and a
// STATUS= line that `systemctl status ostd` shows. Outside systemd (no NOTIFY_SOCKET)
// every call does nothing, so `ostd run` behaves the same on a development machine.
#include <cstdint>
#include <string>

namespace ostd::service {

class SystemdNotifier {
 public:
  // Reads NOTIFY_SOCKET and WATCHDOG_USEC/WATCHDOG_PID once, as libsystemd does.
  SystemdNotifier();

  bool enabled() const { return enabled_; }
  // The watchdog interval systemd asked for (WatchdogSec=), 0 when none.
  int64_t watchdog_interval_us() const { return watchdog_us_; }

  // Once per presented picture: the first call sends READY=1 (with `status`), and a
  // WATCHDOG=1 goes out whenever half the watchdog interval has passed since the last.
  void frame_presented(int64_t now_us, const std::string& status);
  void reloading(const std::string& status);  // RELOADING=1; the next frame is READY=1 again
  void stopping();                            // STOPPING=1
  void status(const std::string& status);     // STATUS=… alone

 private:
  void send(const std::string& message) const;
  bool enabled_ = false;
  bool ready_sent_ = false;
  int64_t watchdog_us_ = 0;
  int64_t last_watchdog_us_ = 0;
};

}  // namespace ostd::service
