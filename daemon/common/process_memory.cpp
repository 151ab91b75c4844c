#include "daemon/common/process_memory.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <limits>
#include <string>

#include "daemon/common/error.hpp"

namespace ostd {
namespace {

constexpr const char* kStatusFile = "/proc/self/status";

// The value of the line "key:<blanks><digits> kB" in bytes. The key must start a line,
// so that a longer key ending in the same letters is never taken for it.
std::optional<uint64_t> kib_field(std::string_view status, std::string_view key) {
  std::size_t at = 0;
  while (at < status.size()) {
    std::size_t end = status.find('\n', at);
    if (end == std::string_view::npos) end = status.size();
    std::string_view line = status.substr(at, end - at);
    at = end + 1;
    if (line.size() <= key.size() || line.substr(0, key.size()) != key || line[key.size()] != ':') {
      continue;
    }
    line.remove_prefix(key.size() + 1);
    while (!line.empty() && (line.front() == ' ' || line.front() == '\t')) line.remove_prefix(1);
    uint64_t kib = 0;
    const auto [ptr, ec] = std::from_chars(line.data(), line.data() + line.size(), kib);
    if (ec != std::errc() || ptr == line.data()) return std::nullopt;
    line.remove_prefix(static_cast<std::size_t>(ptr - line.data()));
    // The kernel writes every size in this file in kB (meaning KiB); any other unit would
    // mean a format this parser does not know, so it is refused rather than guessed.
    if (line != " kB") return std::nullopt;
    if (kib > std::numeric_limits<uint64_t>::max() / 1024) return std::nullopt;
    return kib * 1024;
  }
  return std::nullopt;
}

// Reads the status file into `buffer`; the size read, or -1 with errno set. The memory
// lines come early in the file (about its 20th line), so a truncated read still has them.
ssize_t read_status(std::array<char, 8192>& buffer) {
  const int fd = ::open(kStatusFile, O_RDONLY | O_CLOEXEC);
  if (fd < 0) return -1;
  std::size_t used = 0;
  while (used < buffer.size()) {
    const ssize_t n = ::read(fd, buffer.data() + used, buffer.size() - used);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int saved = errno;
      ::close(fd);
      errno = saved;
      return -1;
    }
    if (n == 0) break;
    used += static_cast<std::size_t>(n);
  }
  ::close(fd);
  return static_cast<ssize_t>(used);
}

}  // namespace

std::optional<ProcessMemory> parse_proc_status(std::string_view status) {
  const std::optional<uint64_t> rss = kib_field(status, "VmRSS");
  const std::optional<uint64_t> peak = kib_field(status, "VmHWM");
  if (!rss || !peak) return std::nullopt;
  return ProcessMemory{*rss, *peak};
}

ProcessMemory read_process_memory() {
  std::array<char, 8192> buffer{};
  const ssize_t n = read_status(buffer);
  if (n < 0) {
    throw Error(std::string(kStatusFile) + ": cannot read: " + std::strerror(errno) +
                " (is /proc mounted?)");
  }
  const std::optional<ProcessMemory> memory =
      parse_proc_status(std::string_view(buffer.data(), static_cast<std::size_t>(n)));
  if (!memory) {
    throw Error(std::string(kStatusFile) +
                ": no VmRSS and VmHWM lines of the form \"VmRSS: <number> kB\"");
  }
  return *memory;
}

std::optional<ProcessMemory> try_read_process_memory() noexcept {
  std::array<char, 8192> buffer{};
  const ssize_t n = read_status(buffer);
  if (n < 0) return std::nullopt;
  return parse_proc_status(std::string_view(buffer.data(), static_cast<std::size_t>(n)));
}

}  // namespace ostd
