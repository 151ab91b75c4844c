#pragma once
// The journal's side of the daemon's log. Under systemd, stderr already goes to the journal
// as text; these entries carry a priority and fields as well, so that a technician can ask
// `journalctl -u ostd OSTD_TRACKING_STATE=lost` or plot OSTD_FPS, not grep text.
#include <string>

#include "daemon/service/status_report.hpp"

namespace ostd::service {

// syslog(3) priorities, as journald stores them in PRIORITY=.
enum class Priority { kError = 3, kWarning = 4, kNotice = 5, kInfo = 6 };

// True when stderr is the journal's stream for this process (systemd sets JOURNAL_STREAM to
// its device:inode): then a line sent here must not also be printed, or it would be
// stored twice.
bool stderr_is_journal();

// Sends one entry through libsystemd (sd_journal_send). Returns false when no journal
// takes it (none running), so the caller can print the line instead.
bool journal_message(Priority priority, const std::string& message);

// The status line as MESSAGE= with OSTD_FPS, OSTD_TRACKING_STATE, OSTD_TRACKED,
// OSTD_FRAMES, OSTD_LATENCY_P50_MS, OSTD_LATENCY_P99_MS and OSTD_DROPPED; notice priority
// while the marker is lost, info otherwise.
bool journal_status(const StatusReport& report);

}  // namespace ostd::service
