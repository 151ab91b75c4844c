#include "daemon/commands/push_commands.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "daemon/commands/commands.hpp"
#include "daemon/common/error.hpp"
#include "daemon/control/control_server.hpp"
#include "daemon/push/bundle.hpp"
#include "daemon/push/releases.hpp"
#include "daemon/runtime/service_runtime.hpp"

namespace ostd::commands {
namespace {

namespace fs = std::filesystem;

struct PushArgs {
  std::string host;
  std::vector<fs::path> items;
  bool rollback = false;
  std::string ssh_config;
  std::string remote_ostd = "ostd";
  std::string remote_dir = "/var/lib/ostd/push";
  std::string remote_socket = "/run/ostd/control.sock";
};

struct ReceiveArgs {
  fs::path dir = "/var/lib/ostd/push";
  fs::path socket = "/run/ostd/control.sock";
  bool rollback = false;
  uint64_t max_bytes = push::BundleLimits{}.max_bytes;
};

// For the remote shell: one argument, whatever it holds.
std::string quoted(const std::string& s) {
  std::string q = "'";
  for (const char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// Runs ssh with `stdin_fd` as its standard input; its stdout and stderr are ours, so the
// box's messages appear on the laptop as the box wrote them. Returns ssh's exit status
// (the remote command's, or 255 when ssh itself failed).
int run_ssh(const PushArgs& a, const std::string& remote_command, int stdin_fd) {
  std::vector<std::string> argv = {"ssh", "-o", "BatchMode=yes"};
  if (!a.ssh_config.empty()) argv.insert(argv.end(), {"-F", a.ssh_config});
  argv.insert(argv.end(), {"--", a.host, remote_command});
  std::cout.flush();
  const pid_t pid = fork();
  if (pid < 0) throw Error("ostd push: fork: cannot start ssh");
  if (pid == 0) {
    if (stdin_fd >= 0) dup2(stdin_fd, 0);
    std::vector<char*> args;
    args.reserve(argv.size() + 1);
    for (std::string& s : argv) args.push_back(s.data());
    args.push_back(nullptr);
    execvp("ssh", args.data());
    std::perror("ostd push: cannot run ssh (is OpenSSH's client installed?)");
    _exit(127);
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 255;
}

int push_command(const PushArgs& a) {
  std::string remote = quoted(a.remote_ostd) + " receive --dir " + quoted(a.remote_dir) +
                       " --control-socket " + quoted(a.remote_socket);
  if (a.rollback) {
    if (!a.items.empty()) {
      std::cerr << "ostd push --rollback: takes a HOST only\n";
      return 2;
    }
    return run_ssh(a, remote + " --rollback", -1) == 0 ? 0 : 1;
  }
  if (a.items.empty()) {
    std::cerr << "ostd push: nothing to push: give the config, calibration or case files and "
                 "folders after HOST\n";
    return 2;
  }
  // Made whole before ssh starts, so that a missing file or a link on the laptop is named
  // here and nothing reaches the box.
  std::unique_ptr<FILE, decltype(&std::fclose)> bundle(std::tmpfile(), &std::fclose);
  if (!bundle) throw Error("ostd push: cannot make a temporary file for the bundle");
  const int fd = fileno(bundle.get());
  push::write_bundle(fd, a.items);
  lseek(fd, 0, SEEK_SET);
  const int status = run_ssh(a, remote, fd);
  if (status == 255) std::cerr << "ostd push: " << a.host << ": ssh failed (see above)\n";
  return status == 0 ? 0 : 1;
}

// Asks the running daemon to take the config that current now points at. nullopt: no
// daemon there (it takes the config when it starts).
std::optional<nlohmann::json> ask_daemon_to_reload(const fs::path& socket) {
  std::error_code ec;
  if (!fs::exists(socket, ec)) return std::nullopt;
  try {
    return nlohmann::json::parse(control::control_request(socket, R"({"cmd":"reload"})", 60000));
  } catch (const Error& e) {
    return nlohmann::json{{"ok", false}, {"error", e.what()}};
  }
}

// Applies what current points at; when the daemon refuses it, puts the links back and
// asks again, so the box runs what it ran before. 0 applied, 1 refused.
int apply(push::Releases& releases, const ReceiveArgs& a, const fs::path& was_current,
          const std::optional<fs::path>& was_previous) {
  const std::optional<nlohmann::json> reply = ask_daemon_to_reload(a.socket);
  if (!reply) {
    std::cout << "ostd receive: no daemon at " << a.socket.string()
              << "; the config runs when it starts\n";
    return 0;
  }
  if (reply->value("ok", false)) {
    std::cout << "ostd receive: the daemon " << reply->value("message", std::string("reloaded"))
              << '\n';
    return 0;
  }
  std::cout << "ostd receive: the daemon refused it: " << reply->value("error", std::string())
            << '\n';
  releases.restore(was_current, was_previous);
  (void)ask_daemon_to_reload(a.socket);
  std::cout << "ostd receive: switched back to " << was_current.string() << '\n';
  return 1;
}

int receive_command(const ReceiveArgs& a) {
  push::Releases releases(a.dir);
  const fs::path was_current = releases.current();
  const std::optional<fs::path> was_previous = releases.previous();
  if (a.rollback) {
    releases.rollback();
    std::cout << "ostd receive: rolled back to " << releases.current().string() << '\n';
    return apply(releases, a, was_current, was_previous);
  }
  const fs::path staging = releases.make_staging();
  try {
    releases.copy_current_into(staging);
    // The bundle lands beside the copy first, so that its checks see only what came.
    const fs::path incoming = staging / ".incoming";
    fs::create_directory(incoming);
    push::BundleLimits limits;
    limits.max_bytes = a.max_bytes;
    push::read_bundle(0, incoming, limits);
    for (const auto& e : fs::directory_iterator(incoming)) {
      const fs::path to = staging / e.path().filename();
      fs::remove_all(to);
      fs::rename(e.path(), to);
    }
    fs::remove(incoming);
    if (!fs::exists(staging / "ostd.toml"))
      throw Error("bundle: no ostd.toml, and the current config has none either");
  } catch (const std::exception& e) {
    std::cout << "ostd receive: refused: " << e.what() << "\nostd receive: the box keeps "
              << was_current.string() << '\n';
    fs::remove_all(staging);
    return 1;
  }
  // The box's own check, exactly as `ostd check-config` runs it: its FILE:LINE messages
  // go back to the laptop.
  if (check_config_command(staging / "ostd.toml") != 0) {
    std::cout << "ostd receive: refused: the config above does not check; the box keeps "
              << was_current.string() << '\n';
    fs::remove_all(staging);
    return 1;
  }
  const fs::path release = releases.commit(staging);
  std::cout << "ostd receive: switched to " << release.string() << " (version "
            << runtime::file_version(release / "ostd.toml") << ")\n";
  const int status = apply(releases, a, was_current, was_previous);
  releases.prune();
  return status;
}

int guarded(const char* name, const std::function<int()>& f) {
  try {
    return f();
  } catch (const std::exception& e) {
    std::cout.flush();
    std::cerr << name << ": " << e.what() << std::endl;
  }
  return 1;
}

}  // namespace

void add_push_commands(CLI::App& app, int& status) {
  auto push = std::make_shared<PushArgs>();
  CLI::App* cmd = app.add_subcommand(
      "push", "Push a config, calibration or case to a box over SSH, checked there; or roll back");
  cmd->add_option("HOST", push->host,
                  "The box, as ssh knows it (user@host, or a Host of ssh_config)")
      ->required();
  cmd->add_option("ITEMS", push->items,
                  "Files and folders: they replace the same names in "
                  "the box's current config");
  cmd->add_flag("--rollback", push->rollback, "Switch the box back to its previous config");
  cmd->add_option("--ssh-config", push->ssh_config, "ssh -F FILE");
  cmd->add_option("--remote-ostd", push->remote_ostd, "The ostd program on the box")
      ->capture_default_str();
  cmd->add_option("--remote-dir", push->remote_dir, "The box's push folder")->capture_default_str();
  cmd->add_option("--remote-socket", push->remote_socket, "The box daemon's control socket")
      ->capture_default_str();
  cmd->callback(
      [push, &status] { status = guarded("ostd push", [&] { return push_command(*push); }); });

  auto receive = std::make_shared<ReceiveArgs>();
  CLI::App* rcv = app.add_subcommand(
      "receive", "On the box (run by ostd push): take a bundle on stdin, check, switch, apply");
  rcv->add_option("--dir", receive->dir, "The push folder")->capture_default_str();
  rcv->add_option("--control-socket", receive->socket, "The daemon's control socket")
      ->capture_default_str();
  rcv->add_flag("--rollback", receive->rollback, "Switch back to the previous config");
  rcv->add_option("--max-bytes", receive->max_bytes, "Largest bundle taken")->capture_default_str();
  rcv->callback([receive, &status] {
    status = guarded("ostd receive", [&] { return receive_command(*receive); });
  });
}

}  // namespace ostd::commands
