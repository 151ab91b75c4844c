#include "daemon/controls/alarm_output.hpp"

#include <gpiod.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "daemon/common/error.hpp"
#include "daemon/controls/gpio_buttons.hpp"

namespace ostd::controls {

namespace {
constexpr const char* kKey = "alarm.line";
}  // namespace

struct AlarmOutput::Request {
  std::string spec;
  LineAddress address;
  gpiod_chip* chip = nullptr;
  gpiod_line_request* request = nullptr;
  ~Request() {
    if (request != nullptr) gpiod_line_request_release(request);
    if (chip != nullptr) gpiod_chip_close(chip);
  }
};

AlarmOutput::AlarmOutput(const config::AlarmConfig& config)
    : request_(std::make_unique<Request>()) {
  if (config.line.empty()) throw Error(std::string(kKey) + ": no line configured");
  request_->spec = config.line;
  request_->address = find_line(config.line, kKey);
  const LineAddress& a = request_->address;
  request_->chip = gpiod_chip_open(a.chip.c_str());
  if (request_->chip == nullptr) {
    throw Error(std::string(kKey) + ": cannot open " + a.chip + ": " + std::strerror(errno));
  }
  gpiod_line_settings* settings = gpiod_line_settings_new();
  gpiod_line_config* line_config = gpiod_line_config_new();
  gpiod_request_config* request_config = gpiod_request_config_new();
  const auto free_configs = [&] {
    gpiod_request_config_free(request_config);
    gpiod_line_config_free(line_config);
    gpiod_line_settings_free(settings);
  };
  if (settings == nullptr || line_config == nullptr || request_config == nullptr) {
    free_configs();
    throw Error(std::string(kKey) + ": out of memory for libgpiod's settings");
  }
  gpiod_line_settings_set_direction(settings, GPIOD_LINE_DIRECTION_OUTPUT);
  gpiod_line_settings_set_active_low(settings, config.active_low);
  // Silent from the moment the line is ours: the request sets the value with the direction.
  gpiod_line_settings_set_output_value(settings, GPIOD_LINE_VALUE_INACTIVE);
  gpiod_request_config_set_consumer(request_config, "ostd-alarm");
  const unsigned offset = a.offset;
  if (gpiod_line_config_add_line_settings(line_config, &offset, 1, settings) < 0) {
    free_configs();
    throw Error(std::string(kKey) + ": libgpiod refused the line settings for " + a.chip);
  }
  request_->request = gpiod_chip_request_lines(request_->chip, request_config, line_config);
  const int e = errno;
  free_configs();
  if (request_->request == nullptr) {
    std::string what = std::string(kKey) + ": cannot request " + a.chip + ":" +
                       std::to_string(a.offset) + " as an output: " + std::strerror(e);
    if (e == EBUSY) what += " (another program holds it)";
    if (e == EACCES)
      what += " (no permission: the board's udev rule gives the gpio group the chips)";
    throw Error(what);
  }
}

AlarmOutput::~AlarmOutput() {
  if (request_ && request_->request != nullptr && on_) {
    gpiod_line_request_set_value(request_->request, request_->address.offset,
                                 GPIOD_LINE_VALUE_INACTIVE);
  }
}

void AlarmOutput::set(bool on) {
  if (on == on_) return;
  if (gpiod_line_request_set_value(request_->request, request_->address.offset,
                                   on ? GPIOD_LINE_VALUE_ACTIVE : GPIOD_LINE_VALUE_INACTIVE) < 0) {
    throw Error(std::string(kKey) + ": cannot set " + describe() + " " + (on ? "on" : "off") +
                ": " + std::strerror(errno));
  }
  on_ = on;
}

std::string AlarmOutput::describe() const {
  const LineAddress& a = request_->address;
  return std::string(kKey) + " = " + request_->spec + " (" +
         std::filesystem::path(a.chip).filename().string() + ":" + std::to_string(a.offset) +
         (a.chip_label.empty() ? "" : ", " + a.chip_label) + ")";
}

std::unique_ptr<AlarmOutput> open_alarm_output(const config::AlarmConfig& config,
                                               std::ostream& log) {
  if (config.line.empty()) return nullptr;
  try {
    return std::make_unique<AlarmOutput>(config);
  } catch (const Error& e) {
    log << "ostd: " << e.what() << "; the nerve alarm is on the display only\n";
    return nullptr;
  }
}

}  // namespace ostd::controls
