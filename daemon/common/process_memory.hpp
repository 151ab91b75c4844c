#pragma once
// The process's resident memory as the kernel counts it (VmRSS and VmHWM of
// /proc/self/status), for the soak benchmark and the daemon's stop line: a daemon that
// runs for a whole training day must not grow, and only the kernel's own figure shows
// what the allocator, OpenCV and the GL driver together keep resident.
#include <cstdint>
#include <optional>
#include <string_view>

namespace ostd {

struct ProcessMemory {
  uint64_t rss_bytes = 0;  // resident now (VmRSS)
  // The high-water mark (VmHWM): never below rss_bytes of the same reading, but the
  // kernel records the mark lazily (when memory is unmapped), so a later reading can be
  // a few pages below an earlier one; the peak over a run is the highest of its readings.
  uint64_t peak_rss_bytes = 0;
};

// The figures in the text of a /proc/PID/status file; nullopt when either line is missing
// or is not "Key: <digits> kB". Pure, for tests with a fixture text.
std::optional<ProcessMemory> parse_proc_status(std::string_view status);

// This process's figures. Allocates nothing (a stack buffer and read(2)), so it can be
// called from inside the frame loop without disturbing what it measures. Throws
// ostd::Error naming /proc/self/status when it cannot be read or parsed.
ProcessMemory read_process_memory();

// The same, nullopt instead of the exception, for a status line that must not fail.
std::optional<ProcessMemory> try_read_process_memory() noexcept;

}  // namespace ostd
