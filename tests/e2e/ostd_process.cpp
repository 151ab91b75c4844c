#include "tests/e2e/ostd_process.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <thread>

namespace ostd::test {
namespace {

std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) {
    if (c == '\'') {
      q += "'\\''";
    } else {
      q += c;
    }
  }
  return q + "'";
}

}  // namespace

std::string read_file(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_file(const std::filesystem::path& file, const std::string& text) {
  std::ofstream out(file, std::ios::binary);
  out << text;
  if (!out) throw std::runtime_error("cannot write " + file.string());
}

std::filesystem::path make_temp_dir(const std::string& name) {
  std::filesystem::path dir =
      std::filesystem::path(OSTD_TEST_TMP) / (name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

std::filesystem::path source_config_dir() {
  return std::filesystem::path(OSTD_SOURCE_DIR) / "config";
}

ProcessResult run_ostd(const std::vector<std::string>& args, int timeout_s) {
  static int counter = 0;
  const std::filesystem::path dir = make_temp_dir("proc" + std::to_string(counter++));
  std::string command = "timeout " + std::to_string(timeout_s) + " " + shell_quote(OSTD_BINARY);
  for (const std::string& a : args) command += " " + shell_quote(a);
  command += " >" + shell_quote((dir / "out").string()) + " 2>" +
             shell_quote((dir / "err").string()) + " </dev/null";
  const int raw = std::system(command.c_str());
  ProcessResult r;
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
  r.out = read_file(dir / "out");
  r.err = read_file(dir / "err");
  std::filesystem::remove_all(dir);
  return r;
}

}  // namespace ostd::test

namespace ostd::test {

BackgroundOstd::BackgroundOstd(const std::vector<std::string>& args,
                               const std::filesystem::path& stderr_file)
    : stderr_file_(stderr_file) {
  std::vector<std::string> storage = {OSTD_BINARY};
  storage.insert(storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  argv.reserve(storage.size() + 1);
  for (std::string& s : storage) argv.push_back(s.data());
  argv.push_back(nullptr);
  const int err_fd = ::open(stderr_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (err_fd < 0) throw std::runtime_error("cannot create " + stderr_file.string());
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(err_fd);
    throw std::runtime_error("cannot fork");
  }
  if (pid == 0) {
    // A test that crashes must not leave a daemon running.
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    const int null_fd = ::open("/dev/null", O_RDWR);
    ::dup2(null_fd, 0);
    ::dup2(null_fd, 1);
    ::dup2(err_fd, 2);
    ::execv(OSTD_BINARY, argv.data());
    ::_exit(127);
  }
  ::close(err_fd);
  pid_ = pid;
}

BackgroundOstd::~BackgroundOstd() {
  if (pid_ > 0) {
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
  }
}

std::string BackgroundOstd::err() const {
  return read_file(stderr_file_);
}

bool BackgroundOstd::reaped() {
  if (pid_ <= 0) return true;
  int status = 0;
  if (::waitpid(pid_, &status, WNOHANG) != pid_) return false;
  exit_status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  pid_ = -1;
  return true;
}

std::size_t BackgroundOstd::wait_for_stderr(const std::string& pattern, int timeout_s,
                                            std::size_t from) {
  const std::regex re(pattern);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(timeout_s);
  for (;;) {
    // Whether it had exited is taken before reading, so that its last words are read.
    const bool exited = reaped();
    const std::string text = err();
    std::smatch m;
    if (from <= text.size()) {
      const std::string tail = text.substr(from);
      if (std::regex_search(tail, m, re)) {
        return from + static_cast<std::size_t>(m.position(0) + m.length(0));
      }
    }
    if (exited || std::chrono::steady_clock::now() > deadline) return std::string::npos;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

int BackgroundOstd::terminate(int timeout_s) {
  if (reaped()) return exit_status_;
  ::kill(pid_, SIGTERM);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(timeout_s);
  while (std::chrono::steady_clock::now() < deadline) {
    if (reaped()) return exit_status_;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ::kill(pid_, SIGKILL);
  ::waitpid(pid_, nullptr, 0);
  pid_ = -1;
  return -1;
}

}  // namespace ostd::test
