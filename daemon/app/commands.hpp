#pragma once
// The subcommands of the ostd binary. Each returns the process exit status:
// 0 success, 1 a problem with the input or the box (message already printed on stderr).
#include <filesystem>
#include <optional>
#include <string>

namespace ostd::app {

struct RunArgs {
  std::filesystem::path config;
  std::optional<std::string> input;          // overrides camera.source
  std::optional<int> frames;                 // overrides run.frames
  std::optional<std::filesystem::path> png;  // overrides display.png
  // The control socket (see daemon/control/); default under systemd:
  // $RUNTIME_DIRECTORY/control.sock, otherwise none.
  std::optional<std::filesystem::path> control_socket;
};
int run_command(const RunArgs& args);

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

}  // namespace ostd::app
