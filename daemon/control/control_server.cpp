#include "daemon/control/control_server.hpp"

#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"

namespace ostd::control {
namespace {

constexpr int kClientTimeoutMs = 1000;

sockaddr_un socket_address(const std::filesystem::path& path) {
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  const std::string s = path.string();
  if (s.size() >= sizeof address.sun_path)
    throw Error(s + ": control socket path too long (at most " +
                std::to_string(sizeof address.sun_path - 1) + " bytes)");
  std::memcpy(address.sun_path, s.c_str(), s.size() + 1);
  return address;
}

// Waits until `fd` is ready for `events` or the deadline passes.
bool wait_for(int fd, short events, int64_t deadline_us) {
  for (;;) {
    const int64_t left_ms = (deadline_us - monotonic_us()) / 1000;
    if (left_ms <= 0) return false;
    pollfd p{fd, events, 0};
    const int n = poll(&p, 1, static_cast<int>(left_ms));
    if (n > 0) return true;
    if (n < 0 && errno != EINTR) return false;
  }
}

bool write_all(int fd, const std::string& data, int64_t deadline_us) {
  std::size_t sent = 0;
  while (sent < data.size()) {
    if (!wait_for(fd, POLLOUT, deadline_us)) return false;
    const ssize_t n = send(fd, data.data() + sent, data.size() - sent, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    sent += static_cast<std::size_t>(n);
  }
  return true;
}

// Reads up to the first newline. Returns false on timeout, error or a line too long.
bool read_line(int fd, std::string& line, std::size_t max_bytes, int64_t deadline_us) {
  char buffer[1024];
  for (;;) {
    if (!wait_for(fd, POLLIN, deadline_us)) return false;
    const ssize_t n = recv(fd, buffer, sizeof buffer, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return false;
    if (n == 0) return !line.empty();  // the peer closed: what came is the request
    line.append(buffer, static_cast<std::size_t>(n));
    if (const auto nl = line.find('\n'); nl != std::string::npos) {
      line.resize(nl);
      return true;
    }
    if (line.size() > max_bytes) return false;
  }
}

}  // namespace

ControlServer::ControlServer(std::filesystem::path path, ControlHandler& handler)
    : path_(std::move(path)), handler_(handler) {
  const sockaddr_un address = socket_address(path_);
  listen_fd_ = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (listen_fd_ < 0) throw Error(path_.string() + ": socket: " + std::strerror(errno));
  // A socket file left by a daemon that was killed would make bind fail; nothing else
  // should be at this path, and a regular file there is refused below by bind.
  struct stat st {};
  if (lstat(path_.c_str(), &st) == 0 && S_ISSOCK(st.st_mode)) unlink(path_.c_str());
  // The group may connect, others may not: the socket's mode is who controls the box.
  const mode_t old_mask = umask(0117);
  const int bound = bind(listen_fd_, reinterpret_cast<const sockaddr*>(&address), sizeof address);
  const int bind_errno = errno;
  umask(old_mask);
  if (bound != 0 || listen(listen_fd_, 8) != 0) {
    const std::string why = std::strerror(bound != 0 ? bind_errno : errno);
    close(listen_fd_);
    throw Error(path_.string() + ": cannot create the control socket: " + why);
  }
  wake_fd_ = eventfd(0, EFD_CLOEXEC);
  if (wake_fd_ < 0) {
    close(listen_fd_);
    unlink(path_.c_str());
    throw Error(path_.string() + ": eventfd: " + std::strerror(errno));
  }
  thread_ = std::thread([this] { serve(); });
}

ControlServer::~ControlServer() {
  const uint64_t one = 1;
  (void)!write(wake_fd_, &one, sizeof one);
  if (thread_.joinable()) thread_.join();
  close(wake_fd_);
  close(listen_fd_);
  unlink(path_.c_str());
}

void ControlServer::serve() {
  for (;;) {
    pollfd p[2] = {{listen_fd_, POLLIN, 0}, {wake_fd_, POLLIN, 0}};
    if (poll(p, 2, -1) < 0) {
      if (errno == EINTR) continue;
      return;
    }
    if (p[1].revents != 0) return;
    const int client = accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
    if (client < 0) continue;
    answer(client);
    close(client);
  }
}

void ControlServer::answer(int client) {
  const int64_t deadline = monotonic_us() + int64_t{kClientTimeoutMs} * 1000;
  std::string line;
  std::string reply;
  if (read_line(client, line, kMaxRequestBytes, deadline)) {
    reply = handle_request_line(line, handler_);
  } else if (line.size() > kMaxRequestBytes) {
    reply =
        error_reply("request longer than " + std::to_string(kMaxRequestBytes) + " bytes").dump() +
        "\n";
  } else {
    reply = error_reply("no complete request line within 1 s").dump() + "\n";
  }
  // The reply gets its own time: a reload may take a while to answer.
  (void)write_all(client, reply, monotonic_us() + int64_t{kClientTimeoutMs} * 1000);
}

std::string control_request(const std::filesystem::path& socket_path, const std::string& request,
                            int timeout_ms) {
  const sockaddr_un address = socket_address(socket_path);
  const int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) throw Error(socket_path.string() + ": socket: " + std::strerror(errno));
  if (connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) != 0) {
    const std::string why = std::strerror(errno);
    close(fd);
    throw Error(socket_path.string() + ": cannot connect to the daemon: " + why +
                " (is ostd running, and may this user use its socket?)");
  }
  const int64_t deadline = monotonic_us() + int64_t{timeout_ms} * 1000;
  std::string reply;
  const bool ok =
      write_all(fd, request + "\n", deadline) && read_line(fd, reply, 1 << 20, deadline);
  close(fd);
  if (!ok)
    throw Error(socket_path.string() + ": no reply from the daemon within " +
                std::to_string(timeout_ms) + " ms");
  return reply;
}

}  // namespace ostd::control
