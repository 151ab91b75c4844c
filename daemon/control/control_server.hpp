#pragma once
// The control socket: a Unix stream socket (never a network one: the box opens none) whose
// file permissions decide who may control the box (0660, the daemon's group). One thread
// accepts connections one at a time; each gets one reply. A client that sends nothing, or
// too much, is cut off after a second, so it cannot block the next one.
#include <atomic>
#include <filesystem>
#include <thread>

#include "daemon/control/control_protocol.hpp"

namespace ostd::control {

class ControlServer {
 public:
  // Creates the socket at `path` (a stale socket file left by a crash is replaced) and
  // starts serving `handler`. Throws ostd::Error naming the path when it cannot.
  ControlServer(std::filesystem::path path, ControlHandler& handler);
  ~ControlServer();  // stops the thread and removes the socket file
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  const std::filesystem::path& path() const { return path_; }

 private:
  void serve();
  void answer(int client);

  std::filesystem::path path_;
  ControlHandler& handler_;
  int listen_fd_ = -1;
  int wake_fd_ = -1;  // an eventfd that tells the thread to stop
  std::thread thread_;
};

// The client's side, for ostdctl and the box's `ostd receive`: sends one request line and
// returns the reply line. Throws ostd::Error naming the socket when it cannot connect or
// no reply comes within `timeout_ms`.
std::string control_request(const std::filesystem::path& socket, const std::string& request,
                            int timeout_ms = 10000);

}  // namespace ostd::control
