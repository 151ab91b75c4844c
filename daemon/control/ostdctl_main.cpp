// ostdctl: asks the running ostd daemon over its control socket (see control_protocol.hpp).
// Exit status: 0 done, 1 the daemon refused (its message on stderr), 2 a usage error,
// 3 no daemon to ask.
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "daemon/common/error.hpp"
#include "daemon/control/control_server.hpp"

namespace {

void print_status(const nlohmann::json& s) {
  // The fields as `ostdctl status --json` has them, one per line for a person.
  for (const auto& [key, value] : s.items()) {
    if (value.is_array()) {
      std::cout << key << ":" << (value.empty() ? " none" : "") << '\n';
      for (const auto& item : value) std::cout << "  " << item.get<std::string>() << '\n';
    } else {
      std::cout << key << ": " << (value.is_string() ? value.get<std::string>() : value.dump())
                << '\n';
    }
  }
}

int ostdctl_main(int argc, char** argv) {
  CLI::App app{
      "ostdctl — ask the running ostd daemon: status, brightness, reload, recalibrate, trainee"};
  std::string socket = "/run/ostd/control.sock";
  bool json = false;
  app.add_option("--socket", socket, "The daemon's control socket")->capture_default_str();
  app.add_flag("--json", json, "Print the daemon's JSON reply as it is");
  app.require_subcommand(1);
  // --json and --socket may also follow the subcommand.
  app.fallthrough();
  CLI::App* status = app.add_subcommand("status", "Tracking, fps, latency, calibration, config");
  std::string level;
  CLI::App* brightness = app.add_subcommand("brightness", "Set the overlay's brightness");
  brightness->add_option("LEVEL", level, "up, down, or a number from 0 to 1")->required();
  CLI::App* reload = app.add_subcommand("reload", "Re-read the configuration and its case");
  std::string recalibrate_action = "start";
  CLI::App* recalibrate = app.add_subcommand(
      "recalibrate",
      "The guided recalibration on the display: start it, confirm the target in view (as a "
      "short press of the button), or cancel it");
  recalibrate->add_option("ACTION", recalibrate_action, "start (the default), confirm or cancel")
      ->check(CLI::IsMember({"start", "confirm", "cancel"}));
  std::string trainee;
  CLI::App* trainee_command = app.add_subcommand(
      "trainee", "Who trains from now on: the session being recorded ends, a new one starts");
  trainee_command->add_option("NAME", trainee, "The trainee's name or id")->required();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }

  nlohmann::json request;
  if (*status) request = {{"cmd", "status"}};
  if (*reload) request = {{"cmd", "reload"}};
  if (*recalibrate) request = {{"cmd", "recalibrate"}, {"action", recalibrate_action}};
  if (*trainee_command) request = {{"cmd", "trainee"}, {"name", trainee}};
  if (*brightness) {
    if (level == "up" || level == "down") {
      request = {{"cmd", "brightness"}, {"step", level == "up" ? 1 : -1}};
    } else {
      std::size_t used = 0;
      double value = -1;
      try {
        value = std::stod(level, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != level.size()) {
        std::cerr << "ostdctl brightness: expected up, down or a number from 0 to 1, got \""
                  << level << "\"\n";
        return 2;
      }
      // The daemon checks the range too; this only keeps the request a number.
      request = {{"cmd", "brightness"}, {"value", value}};
    }
  }

  nlohmann::json reply;
  try {
    reply = nlohmann::json::parse(ostd::control::control_request(socket, request.dump()));
  } catch (const ostd::Error& e) {
    std::cerr << "ostdctl: " << e.what() << '\n';
    return 3;
  } catch (const nlohmann::json::exception& e) {
    std::cerr << "ostdctl: the daemon's reply is not JSON: " << e.what() << '\n';
    return 1;
  }
  if (json) std::cout << reply.dump() << '\n';
  if (!reply.value("ok", false)) {
    std::cerr << "ostdctl: " << reply.value("error", std::string("refused")) << '\n';
    return 1;
  }
  if (json) return 0;
  if (*status) {
    print_status(reply.at("status"));
  } else if (*brightness) {
    std::cout << "brightness " << reply.at("brightness").dump() << '\n';
  } else if (reply.contains("message")) {
    std::cout << reply.at("message").get<std::string>() << '\n';
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return ostdctl_main(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "ostdctl: " << e.what() << '\n';
  }
  return 1;
}
