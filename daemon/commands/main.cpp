// ostd: the optical see-through headset daemon and its tools, one binary with subcommands.
#include <iostream>

#include <CLI/CLI.hpp>

#ifdef OSTD_WITH_BENCH
#include "daemon/commands/bench_command.hpp"
#endif
#include "daemon/commands/calibrate_camera_command.hpp"
#include "daemon/commands/calibrate_eye_command.hpp"
#include "daemon/commands/calibrate_spaam_command.hpp"
#include "daemon/commands/calibrate_tool_command.hpp"
#include "daemon/commands/calibration_commands.hpp"
#include "daemon/commands/commands.hpp"
#include "daemon/commands/push_commands.hpp"
#include "daemon/commands/session_commands.hpp"
#include "daemon/runtime/session.hpp"

#ifndef OSTD_VERSION
#define OSTD_VERSION "unknown"
#endif

namespace {

int ostd_main(int argc, char** argv) {
  using ostd::runtime::default_config_path;
  CLI::App app{"ostd — optical see-through overlay for dental implant training"};
  // CLI11 prints the version string as it is, so it carries its own newline.
  app.set_version_flag("--version", std::string("ostd ") + OSTD_VERSION + "\n");
  app.require_subcommand(1);

  ostd::runtime::RunOptions run;
  run.config = default_config_path();
  std::string run_input;
  int run_frames = -1;
  std::string run_png;
  CLI::App* cmd_run = app.add_subcommand(
      "run", "Run the overlay daemon: capture, track, render, present; status on stderr");
  cmd_run->add_option("--config", run.config, "Configuration file")->capture_default_str();
  cmd_run->add_option("--input", run_input, "Frame source URI, overrides camera.source");
  cmd_run->add_option("--frames", run_frames, "Stop after N frames, overrides run.frames")
      ->check(CLI::NonNegativeNumber);
  cmd_run->add_option("--png", run_png,
                      "Write the microdisplay picture here, overrides display.png");
  std::string run_socket;
  cmd_run->add_option("--control-socket", run_socket,
                      "Control socket for ostdctl (default under systemd: /run/ostd/control.sock)");

  std::string check_file;
  CLI::App* cmd_check = app.add_subcommand(
      "check-config", "Check a configuration file; one FILE:LINE: line per problem");
  cmd_check->add_option("FILE", check_file, "Configuration file")->required();

  ostd::commands::TrackArgs track;
  track.config = default_config_path();
  CLI::App* cmd_track =
      app.add_subcommand("track", "Track the marker in a frame source and print each frame's pose");
  cmd_track->add_option("--config", track.config, "Configuration file")->capture_default_str();
  cmd_track->add_option("--input", track.input, "Frame source URI (v4l2:, images:, video:, sim:)")
      ->required();
  cmd_track->add_option("--frames", track.frames, "Stop after N frames (0: until the source ends)")
      ->check(CLI::NonNegativeNumber);
  cmd_track->add_flag("--json", track.json, "One JSON object per frame on stdout");

  ostd::commands::RenderArgs render;
  render.config = default_config_path();
  CLI::App* cmd_render =
      app.add_subcommand("render", "Render the microdisplay picture for one marker pose to PNG");
  cmd_render->add_option("--config", render.config, "Configuration file")->capture_default_str();
  cmd_render->add_option("--pose", render.pose, "JSON file {\"T_cam_marker\": [16 numbers]}")
      ->required();
  cmd_render->add_option("--out", render.out, "PNG file to write")->required();

  // These subcommands register themselves and run from CLI11's callback, which sets the
  // exit status here.
  int status = -1;
  CLI::App* cmd_calibrate = app.add_subcommand(
      "calibrate",
      "Calibrate the camera, the eye←camera geometry, a human eye (SPAAM), or the handpiece");
  cmd_calibrate->require_subcommand(1);
  ostd::commands::add_calibrate_camera_command(*cmd_calibrate, status);
  ostd::commands::add_calibrate_eye_command(*cmd_calibrate, status);
  ostd::commands::add_calibrate_spaam_command(*cmd_calibrate, status);
  ostd::commands::add_calibrate_tool_command(*cmd_calibrate, status);
  ostd::commands::add_calibration_commands(app, status);
  ostd::commands::add_push_commands(app, status);
  ostd::commands::add_session_commands(app, status);
#ifdef OSTD_WITH_BENCH
  ostd::commands::add_bench_commands(app, status);
#endif

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int status = app.exit(e);
    // --help and --version are successes; every other parse error is a usage error.
    return status == 0 ? 0 : 2;
  }

  if (status >= 0) return status;
  if (*cmd_run) {
    // Given means given: `--input ""` is refused as camera.source = "" would be, never
    // taken for "not given" and replaced by the config's source.
    if (cmd_run->count("--input") > 0) run.input = run_input;
    if (run_frames >= 0) run.frames = run_frames;
    if (!run_png.empty()) run.png = run_png;
    if (!run_socket.empty()) run.control_socket = run_socket;
    return ostd::commands::run_command(run);
  }
  if (*cmd_check) return ostd::commands::check_config_command(check_file);
  if (*cmd_track) return ostd::commands::track_command(track);
  if (*cmd_render) return ostd::commands::render_command(render);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  // Each subcommand reports its own errors; this is the last resort for what escapes
  // them (out of memory while setting up the command line, say), so that the journal
  // still gets a line and systemd an exit status instead of an abort.
  try {
    return ostd_main(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "ostd: " << e.what() << std::endl;
  } catch (...) {
    std::cerr << "ostd: unknown error" << std::endl;
  }
  return 1;
}
