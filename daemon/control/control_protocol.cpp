#include "daemon/control/control_protocol.hpp"

#include <algorithm>
#include <cmath>
#include <exception>

namespace ostd::control {

nlohmann::json error_reply(const std::string& message) {
  return {{"ok", false}, {"error", message}};
}

namespace {

nlohmann::json dispatch(const nlohmann::json& request, ControlHandler& handler) {
  if (!request.is_object()) return error_reply("expected a JSON object like {\"cmd\":\"status\"}");
  const auto cmd_it = request.find("cmd");
  if (cmd_it == request.end() || !cmd_it->is_string())
    return error_reply(
        "missing \"cmd\": expected one of status, brightness, reload, recalibrate, trainee");
  const std::string cmd = cmd_it->get<std::string>();
  if (cmd == "status") return handler.status();
  if (cmd == "reload") return handler.reload();
  if (cmd == "recalibrate") {
    const auto action = request.find("action");
    if (action == request.end()) return handler.recalibrate("start");
    if (!action->is_string() || (*action != "start" && *action != "confirm" && *action != "cancel"))
      return error_reply(
          "recalibrate: \"action\" must be \"start\", \"confirm\" or \"cancel\", got " +
          action->dump());
    return handler.recalibrate(action->get<std::string>());
  }
  if (cmd == "trainee") {
    const auto name = request.find("name");
    if (name == request.end() || !name->is_string())
      return error_reply("trainee: expected \"name\", a string of 1 to " +
                         std::to_string(kMaxTraineeBytes) + " characters");
    const std::string n = name->get<std::string>();
    const bool printable = std::none_of(n.begin(), n.end(), [](char c) {
      return static_cast<unsigned char>(c) < 0x20 || c == 0x7f;
    });
    if (n.empty() || n.size() > kMaxTraineeBytes || !printable)
      return error_reply("trainee: \"name\" must be 1 to " + std::to_string(kMaxTraineeBytes) +
                         " printable characters, got " + name->dump());
    return handler.set_trainee(n);
  }
  if (cmd == "brightness") {
    const auto value = request.find("value");
    const auto step = request.find("step");
    if ((value == request.end()) == (step == request.end()))
      return error_reply(
          "brightness: expected exactly one of \"value\" (0..1) or \"step\" (1 or -1)");
    if (value != request.end()) {
      if (!value->is_number()) return error_reply("brightness: \"value\" must be a number 0..1");
      const double v = value->get<double>();
      if (!std::isfinite(v) || v < 0.0 || v > 1.0)
        return error_reply("brightness: \"value\" must be from 0 to 1, got " + value->dump());
      return handler.set_brightness(v);
    }
    if (!step->is_number_integer() || (step->get<int>() != 1 && step->get<int>() != -1))
      return error_reply("brightness: \"step\" must be 1 or -1, got " + step->dump());
    return handler.step_brightness(step->get<int>());
  }
  return error_reply("unknown cmd \"" + cmd +
                     "\": expected one of status, brightness, reload, recalibrate, trainee");
}

}  // namespace

std::string handle_request_line(const std::string& line, ControlHandler& handler) {
  nlohmann::json reply;
  try {
    reply = dispatch(nlohmann::json::parse(line), handler);
  } catch (const nlohmann::json::exception& e) {
    reply = error_reply(std::string("not JSON: ") + e.what());
  } catch (const std::exception& e) {
    reply = error_reply(e.what());
  }
  // Replacement characters instead of an exception for bytes that are not UTF-8 (a
  // message that quotes a bad request).
  return reply.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

}  // namespace ostd::control
