#pragma once
// The subcommands of the ostd binary. Each returns the process exit status:
// 0 success, 1 a problem with the input or the box (message already printed on stderr).
#include <filesystem>
#include <optional>
#include <string>

#include "daemon/runtime/service_runtime.hpp"

namespace ostd::commands {

// `ostd run`: the daemon, with the command line's overrides.
int run_command(const runtime::RunOptions& options);

int check_config_command(const std::filesystem::path& file);

struct TrackArgs {
  std::filesystem::path config;
  std::string input;
  int frames = 0;  // 0: until the source ends
  bool json = false;
};
int track_command(const TrackArgs& args);

struct RenderArgs {
  std::filesystem::path config;
  std::filesystem::path pose;
  std::filesystem::path out;
};
int render_command(const RenderArgs& args);

}  // namespace ostd::commands
