// The process memory figures: the parser on fixture texts (a real status file, and the
// ways one can be malformed), and the live figures following a buffer the test touches.
#include <gtest/gtest.h>

#include <cstddef>
#include <cstring>
#include <memory>
#include <optional>
#include <string>

#include "daemon/common/process_memory.hpp"

namespace ostd {
namespace {

constexpr uint64_t kMiB = 1024 * 1024;

// The head of a real /proc/self/status (Linux 6.x), tabs and padding as the kernel
// writes them.
const std::string kStatus =
    "Name:\tostd\n"
    "Umask:\t0022\n"
    "State:\tR (running)\n"
    "Tgid:\t19518\n"
    "VmPeak:\t  312060 kB\n"
    "VmSize:\t  303060 kB\n"
    "VmLck:\t       0 kB\n"
    "VmPin:\t       0 kB\n"
    "VmHWM:\t  131732 kB\n"
    "VmRSS:\t  101732 kB\n"
    "RssAnon:\t   80112 kB\n"
    "RssFile:\t   21620 kB\n"
    "Threads:\t3\n";

TEST(ProcessMemory, ParsesVmRssAndVmHwmInBytes) {
  const std::optional<ProcessMemory> m = parse_proc_status(kStatus);
  ASSERT_TRUE(m.has_value());
  EXPECT_EQ(m->rss_bytes, 101732u * 1024u);
  EXPECT_EQ(m->peak_rss_bytes, 131732u * 1024u);
}

TEST(ProcessMemory, LastLineWithoutNewlineAndSpacesInsteadOfTabs) {
  const std::optional<ProcessMemory> m = parse_proc_status("VmHWM: 2048 kB\nVmRSS:   1024 kB");
  ASSERT_TRUE(m.has_value());
  EXPECT_EQ(m->rss_bytes, 1024u * 1024u);
  EXPECT_EQ(m->peak_rss_bytes, 2048u * 1024u);
}

TEST(ProcessMemory, RefusesMalformedText) {
  EXPECT_FALSE(parse_proc_status("")) << "empty";
  EXPECT_FALSE(parse_proc_status("Name:\tkthreadd\nState:\tS (sleeping)\n"))
      << "a kernel thread has no memory lines";
  EXPECT_FALSE(parse_proc_status("VmHWM:\t 2048 kB\n")) << "VmRSS missing";
  EXPECT_FALSE(parse_proc_status("VmRSS:\t 1024 kB\n")) << "VmHWM missing";
  EXPECT_FALSE(parse_proc_status("VmHWM:\t 2048 kB\nVmRSS:\t lots kB\n")) << "no number";
  EXPECT_FALSE(parse_proc_status("VmHWM:\t 2048 kB\nVmRSS:\t 1024\n")) << "no unit";
  EXPECT_FALSE(parse_proc_status("VmHWM:\t 2048 kB\nVmRSS:\t 1024 MB\n")) << "unknown unit";
  EXPECT_FALSE(parse_proc_status("VmHWM:\t 2048 kB\nVmRSS:\t -1024 kB\n")) << "negative";
  EXPECT_FALSE(parse_proc_status("VmHWM:\t 2048 kB\nVmRSS:\t 99999999999999999999 kB\n"))
      << "does not fit 64 bits";
  EXPECT_FALSE(parse_proc_status("VmHWM:\t 2048 kB\nXVmRSS:\t 1024 kB\n"))
      << "a key only ending in VmRSS is another key";
}

TEST(ProcessMemory, ReadsThisProcess) {
  const ProcessMemory m = read_process_memory();
  EXPECT_GT(m.rss_bytes, 0u);
  EXPECT_GE(m.peak_rss_bytes, m.rss_bytes);
  const std::optional<ProcessMemory> again = try_read_process_memory();
  ASSERT_TRUE(again.has_value());
  EXPECT_GE(again->peak_rss_bytes, again->rss_bytes);
}

TEST(ProcessMemory, FollowsATouched64MiBBuffer) {
  const ProcessMemory before = read_process_memory();
  constexpr std::size_t kSize = 64 * kMiB;
  // Fresh pages from mmap are not resident until written; writing every byte makes all
  // of them resident, and the volatile read keeps the compiler from dropping the writes.
  const std::unique_ptr<char[]> buffer(new char[kSize]);
  std::memset(buffer.get(), 0x5a, kSize);
  const volatile char* probe = buffer.get();
  EXPECT_EQ(probe[kSize - 1], 0x5a);

  const ProcessMemory after = read_process_memory();
  // 60 and not 64 MiB: the kernel's RSS counters are per-CPU approximations that may lag
  // by a few pages.
  EXPECT_GE(after.rss_bytes, before.rss_bytes + 60 * kMiB);
  EXPECT_GE(after.peak_rss_bytes, before.rss_bytes + 60 * kMiB);
  EXPECT_GE(after.peak_rss_bytes, after.rss_bytes);
}

}  // namespace
}  // namespace ostd
