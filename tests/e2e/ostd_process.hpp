#pragma once
// Runs the built ostd binary as a user would, capturing its exit status, stdout and
// stderr. Every run is bounded by timeout(1), so a hang fails the test instead of
// stalling CI.
#include <filesystem>
#include <string>
#include <vector>

namespace ostd::test {

struct ProcessResult {
  int status = -1;  // exit status; 124 when timeout(1) had to stop it
  std::string out;
  std::string err;
};

ProcessResult run_ostd(const std::vector<std::string>& args, int timeout_s = 120);

// A fresh empty folder under the build tree's temporary area, removed by the caller.
std::filesystem::path make_temp_dir(const std::string& name);

std::string read_file(const std::filesystem::path& file);
void write_file(const std::filesystem::path& file, const std::string& text);

// The repository's config/ folder, for the shipped calibration and case.
std::filesystem::path source_config_dir();

}  // namespace ostd::test
