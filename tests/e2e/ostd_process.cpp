#include "tests/e2e/ostd_process.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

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
  const std::filesystem::path dir =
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
