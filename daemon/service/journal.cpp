#include "daemon/service/journal.hpp"

#include <sys/stat.h>

#include <cstdio>
#include <cstdlib>

#include <systemd/sd-journal.h>

namespace ostd::service {

bool stderr_is_journal() {
  const char* stream = std::getenv("JOURNAL_STREAM");
  if (stream == nullptr) return false;
  unsigned long long device = 0;
  unsigned long long inode = 0;
  if (std::sscanf(stream, "%llu:%llu", &device, &inode) != 2) return false;
  struct stat st {};
  if (fstat(2, &st) != 0) return false;
  return static_cast<unsigned long long>(st.st_dev) == device &&
         static_cast<unsigned long long>(st.st_ino) == inode;
}

bool journal_message(Priority priority, const std::string& message) {
  return sd_journal_send("MESSAGE=%s", message.c_str(), "PRIORITY=%d", static_cast<int>(priority),
                         "SYSLOG_IDENTIFIER=ostd", nullptr) >= 0;
}

bool journal_status(const StatusReport& r) {
  const Priority priority = r.tracking_state == "lost" ? Priority::kNotice : Priority::kInfo;
  return sd_journal_send("MESSAGE=%s", r.line.c_str(), "PRIORITY=%d", static_cast<int>(priority),
                         "SYSLOG_IDENTIFIER=ostd", "OSTD_FPS=%.1f", r.fps, "OSTD_TRACKING_STATE=%s",
                         r.tracking_state.c_str(), "OSTD_TRACKED=%llu", r.tracked,
                         "OSTD_FRAMES=%llu", r.frames, "OSTD_LATENCY_P50_MS=%.1f", r.latency_p50_ms,
                         "OSTD_LATENCY_P99_MS=%.1f", r.latency_p99_ms, "OSTD_DROPPED=%llu",
                         r.dropped, nullptr) >= 0;
}

}  // namespace ostd::service
