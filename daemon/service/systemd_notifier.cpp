#include "daemon/service/systemd_notifier.hpp"

#include <cstdlib>

#include <systemd/sd-daemon.h>

namespace ostd::service {

SystemdNotifier::SystemdNotifier() {
  const char* socket = std::getenv("NOTIFY_SOCKET");
  enabled_ = socket != nullptr && *socket != '\0';
  uint64_t usec = 0;
  // Also checks WATCHDOG_PID, so a child that inherited the environment does not feed
  // its parent's watchdog.
  if (sd_watchdog_enabled(0, &usec) > 0) watchdog_us_ = static_cast<int64_t>(usec);
}

void SystemdNotifier::send(const std::string& message) const {
  if (!enabled_) return;
  // A failure to notify is not the overlay's problem: systemd will time the start or the
  // watchdog out and say so in the journal.
  (void)sd_notify(0, message.c_str());
}

void SystemdNotifier::frame_presented(int64_t now_us, const std::string& status) {
  if (!enabled_) return;
  if (!ready_sent_) {
    ready_sent_ = true;
    last_watchdog_us_ = now_us;
    send("READY=1\nWATCHDOG=1\nSTATUS=" + status);
    return;
  }
  // Half the interval, as sd_watchdog_enabled(3) recommends: one late frame must not be
  // mistaken for a hang.
  if (watchdog_us_ > 0 && now_us - last_watchdog_us_ >= watchdog_us_ / 2) {
    last_watchdog_us_ = now_us;
    send("WATCHDOG=1");
  }
}

void SystemdNotifier::reloading(const std::string& status) {
  send("RELOADING=1\nSTATUS=" + status);
  ready_sent_ = false;
}

void SystemdNotifier::stopping() {
  send("STOPPING=1\nSTATUS=stopping");
}

void SystemdNotifier::status(const std::string& status) {
  send("STATUS=" + status);
}

}  // namespace ostd::service
