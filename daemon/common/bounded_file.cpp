#include "daemon/common/bounded_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <initializer_list>
#include <utility>

#include "daemon/common/error.hpp"

namespace ostd {
namespace {

// What a file that is not a regular one is, in the words of ls and stat(1).
std::string kind_of(mode_t mode) {
  if (S_ISDIR(mode)) return std::strerror(EISDIR);  // "Is a directory", as read(2) says it
  if (S_ISFIFO(mode)) return "not a regular file (a FIFO)";
  if (S_ISCHR(mode)) return "not a regular file (a character device)";
  if (S_ISBLK(mode)) return "not a regular file (a block device)";
  if (S_ISSOCK(mode)) return "not a regular file (a socket)";
  return "not a regular file";
}

std::string too_large(std::string_view what, std::uintmax_t size, std::uintmax_t max_bytes) {
  return std::string(what) + " too large: " + describe_bytes(size) + " (at most " +
         describe_bytes(max_bytes) + ")";
}

class Descriptor {
 public:
  explicit Descriptor(int fd) : fd_(fd) {}
  ~Descriptor() {
    if (fd_ >= 0) ::close(fd_);
  }
  Descriptor(const Descriptor&) = delete;
  Descriptor& operator=(const Descriptor&) = delete;
  int get() const { return fd_; }

 private:
  int fd_;
};

// Opens `file` and checks the descriptor; sets `problem` and returns -1 when refused.
// O_NONBLOCK makes opening a FIFO without a writer return at once instead of waiting.
int open_checked(const std::filesystem::path& file, std::string_view what, std::uintmax_t max_bytes,
                 struct stat& st, std::string& problem) {
  const std::string cannot = "cannot read " + std::string(what) + ": ";
  const int fd = ::open(file.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (fd < 0) {
    problem = cannot + std::strerror(errno);
    return -1;
  }
  if (::fstat(fd, &st) != 0) {
    problem = cannot + std::strerror(errno);
    ::close(fd);
    return -1;
  }
  if (!S_ISREG(st.st_mode)) {
    problem = cannot + kind_of(st.st_mode);
    ::close(fd);
    return -1;
  }
  if (static_cast<std::uintmax_t>(st.st_size) > max_bytes) {
    problem = too_large(what, static_cast<std::uintmax_t>(st.st_size), max_bytes);
    ::close(fd);
    return -1;
  }
  return fd;
}

}  // namespace

std::string describe_bytes(std::uintmax_t bytes) {
  // Whole units where the size is one (caps are), exact bytes otherwise, so that a size
  // and a cap close to it never print alike.
  constexpr std::uintmax_t kKiB = 1024, kMiB = kKiB * 1024, kGiB = kMiB * 1024;
  for (const auto& [unit, name] :
       {std::pair{kGiB, " GiB"}, std::pair{kMiB, " MiB"}, std::pair{kKiB, " KiB"}}) {
    if (bytes >= unit && bytes % unit == 0) return std::to_string(bytes / unit) + name;
  }
  return std::to_string(bytes) + " bytes";
}

std::optional<std::string> try_read_bounded_file(const std::filesystem::path& file,
                                                 std::string_view what, std::uintmax_t max_bytes,
                                                 std::string& problem) {
  struct stat st {};
  const Descriptor fd(open_checked(file, what, max_bytes, st, problem));
  if (fd.get() < 0) return std::nullopt;

  // The size is a hint, not a promise (a file still being written, a /proc file that says
  // 0): reading stops one byte past the cap, so a file that grows is refused too.
  std::string bytes;
  bytes.reserve(static_cast<std::size_t>(st.st_size));
  char buffer[1 << 16];
  for (;;) {
    const std::uintmax_t room = max_bytes + 1 - bytes.size();
    const std::size_t want = room < sizeof buffer ? static_cast<std::size_t>(room) : sizeof buffer;
    const ssize_t n = ::read(fd.get(), buffer, want);
    if (n < 0) {
      if (errno == EINTR) continue;
      problem = "cannot read " + std::string(what) + ": " + std::strerror(errno);
      return std::nullopt;
    }
    if (n == 0) break;
    bytes.append(buffer, static_cast<std::size_t>(n));
    if (bytes.size() > max_bytes) {
      problem = std::string(what) + " too large: it grew past " + describe_bytes(max_bytes) +
                " while being read";
      return std::nullopt;
    }
  }
  return bytes;
}

std::string read_bounded_file(const std::filesystem::path& file, std::string_view what,
                              std::uintmax_t max_bytes) {
  std::string problem;
  std::optional<std::string> bytes = try_read_bounded_file(file, what, max_bytes, problem);
  if (!bytes) throw Error(file.string() + ": " + problem);
  return std::move(*bytes);
}

std::string bounded_file_problem(const std::filesystem::path& file, std::string_view what,
                                 std::uintmax_t max_bytes) {
  struct stat st {};
  std::string problem;
  const Descriptor fd(open_checked(file, what, max_bytes, st, problem));
  return problem;
}

}  // namespace ostd
