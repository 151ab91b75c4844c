#include "daemon/controls/gpio_buttons.hpp"

#include <gpiod.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <map>
#include <utility>

#include "daemon/common/error.hpp"

namespace ostd::controls {
namespace {

namespace fs = std::filesystem;

// Each chip in /dev in name order, so that the first line of a name wins the same way
// on every boot.
std::vector<std::string> chip_paths() {
  std::vector<std::string> paths;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator("/dev", ec)) {
    const std::string path = entry.path().string();
    if (entry.path().filename().string().starts_with("gpiochip") &&
        gpiod_is_gpiochip_device(path.c_str())) {
      paths.push_back(path);
    }
  }
  std::sort(paths.begin(), paths.end());
  return paths;
}

struct Chip {
  explicit Chip(const std::string& path) : chip(gpiod_chip_open(path.c_str())) {}
  ~Chip() {
    if (chip != nullptr) gpiod_chip_close(chip);
  }
  Chip(const Chip&) = delete;
  Chip& operator=(const Chip&) = delete;
  std::string label() const {
    gpiod_chip_info* info = gpiod_chip_get_info(chip);
    if (info == nullptr) return {};
    std::string l = gpiod_chip_info_get_label(info);
    gpiod_chip_info_free(info);
    return l;
  }
  gpiod_chip* chip;
};

}  // namespace

LineAddress find_line(const std::string& spec, const std::string& key) {
  const std::vector<std::string> chips = chip_paths();
  const size_t colon = spec.rfind(':');
  const bool has_offset = colon != std::string::npos && colon + 1 < spec.size() &&
                          std::all_of(spec.begin() + static_cast<long>(colon) + 1, spec.end(),
                                      [](char c) { return c >= '0' && c <= '9'; });
  if (has_offset) {
    const std::string chip_name = spec.substr(0, colon);
    const unsigned offset = static_cast<unsigned>(std::stoul(spec.substr(colon + 1)));
    for (const std::string& path : chips) {
      Chip chip(path);
      if (chip.chip == nullptr) continue;
      const std::string label = chip.label();
      if (path == chip_name || fs::path(path).filename() == chip_name || label == chip_name) {
        gpiod_chip_info* info = gpiod_chip_get_info(chip.chip);
        const size_t lines = info != nullptr ? gpiod_chip_info_get_num_lines(info) : 0;
        if (info != nullptr) gpiod_chip_info_free(info);
        if (offset >= lines) {
          std::string what = key;
          for (const std::string& part :
               {std::string(": \""), spec, std::string("\": "), path, std::string(" ("), label,
                std::string(") has "), std::to_string(lines), std::string(" lines, offsets 0 to "),
                std::to_string(lines == 0 ? 0 : lines - 1)}) {
            what += part;
          }
          throw Error(what);
        }
        return {path, offset, label};
      }
    }
    throw Error(key + ": \"" + spec + "\": no GPIO chip named or labelled \"" + chip_name + "\"" +
                (chips.empty() ? " (this machine has no /dev/gpiochip*)" : ""));
  }
  std::string searched;
  for (const std::string& path : chips) {
    Chip chip(path);
    if (chip.chip == nullptr) continue;
    const int offset = gpiod_chip_get_line_offset_from_name(chip.chip, spec.c_str());
    if (offset >= 0) return {path, static_cast<unsigned>(offset), chip.label()};
    searched += (searched.empty() ? "" : ", ") + path + " (" + chip.label() + ")";
  }
  throw Error(
      key + ": no GPIO line named \"" + spec + "\" on " +
      (searched.empty() ? std::string("this machine, which has no /dev/gpiochip*") : searched) +
      "; give its name as the board calls it, or CHIP:OFFSET");
}

struct GpioButtons::Request {
  std::string chip_path;
  gpiod_chip* chip = nullptr;
  gpiod_line_request* request = nullptr;
  gpiod_edge_event_buffer* events = nullptr;
  ~Request() {
    if (events != nullptr) gpiod_edge_event_buffer_free(events);
    if (request != nullptr) gpiod_line_request_release(request);
    if (chip != nullptr) gpiod_chip_close(chip);
  }
};

GpioButtons::GpioButtons(const std::vector<Line>& lines, const config::ButtonsConfig& config) {
  const int64_t debounce_us = int64_t{config.debounce_ms} * 1000;
  const int64_t long_us = int64_t{config.long_press_ms} * 1000;
  std::map<std::string, std::vector<size_t>> by_chip;  // chip path → buttons on it
  for (const Line& line : lines) {
    Button b{line.key, find_line(line.spec, line.key), 0, PressDetector(debounce_us, long_us)};
    for (const Button& other : buttons_) {
      if (other.address.chip == b.address.chip && other.address.offset == b.address.offset) {
        throw Error(line.key + ": \"" + line.spec + "\" is the same line as " + other.key);
      }
    }
    by_chip[b.address.chip].push_back(buttons_.size());
    buttons_.push_back(std::move(b));
  }

  gpiod_line_settings* settings = gpiod_line_settings_new();
  gpiod_line_config* line_config = gpiod_line_config_new();
  gpiod_request_config* request_config = gpiod_request_config_new();
  auto free_configs = [&] {
    gpiod_request_config_free(request_config);
    gpiod_line_config_free(line_config);
    gpiod_line_settings_free(settings);
  };
  if (settings == nullptr || line_config == nullptr || request_config == nullptr) {
    free_configs();
    throw Error("buttons: out of memory for libgpiod's settings");
  }
  gpiod_line_settings_set_direction(settings, GPIOD_LINE_DIRECTION_INPUT);
  gpiod_line_settings_set_edge_detection(settings, GPIOD_LINE_EDGE_BOTH);
  gpiod_line_settings_set_active_low(settings, config.active_low);
  gpiod_line_settings_set_debounce_period_us(settings, static_cast<unsigned long>(debounce_us));
  // Timestamps on the clock of the frames, so a press can be placed among them.
  gpiod_line_settings_set_event_clock(settings, GPIOD_LINE_CLOCK_MONOTONIC);
  const std::map<std::string, gpiod_line_bias> biases = {{"pull-up", GPIOD_LINE_BIAS_PULL_UP},
                                                         {"pull-down", GPIOD_LINE_BIAS_PULL_DOWN},
                                                         {"disabled", GPIOD_LINE_BIAS_DISABLED},
                                                         {"as-is", GPIOD_LINE_BIAS_AS_IS}};
  gpiod_line_settings_set_bias(settings, biases.at(config.bias));
  gpiod_request_config_set_consumer(request_config, "ostd");

  try {
    for (const auto& [chip_path, members] : by_chip) {
      auto request = std::make_unique<Request>();
      request->chip_path = chip_path;
      request->chip = gpiod_chip_open(chip_path.c_str());
      if (request->chip == nullptr) {
        throw Error(buttons_[members.front()].key + ": cannot open " + chip_path + ": " +
                    std::strerror(errno));
      }
      std::vector<unsigned> offsets;
      for (const size_t i : members) {
        offsets.push_back(buttons_[i].address.offset);
        buttons_[i].request = requests_.size();
      }
      gpiod_line_config_reset(line_config);
      if (gpiod_line_config_add_line_settings(line_config, offsets.data(), offsets.size(),
                                              settings) < 0) {
        throw Error("buttons: libgpiod refused the line settings for " + chip_path);
      }
      request->request = gpiod_chip_request_lines(request->chip, request_config, line_config);
      if (request->request == nullptr) {
        const int e = errno;
        std::string keys;
        for (const size_t i : members) {
          if (!keys.empty()) keys += ", ";
          keys += buttons_[i].key;
        }
        keys += ": cannot request the lines of ";
        keys += chip_path;
        keys += ": ";
        keys += std::strerror(e);
        if (e == EBUSY) keys += " (another program holds them)";
        if (e == EACCES)
          keys += " (no permission: the board's udev rule gives the gpio group the chips)";
        throw Error(keys);
      }
      request->events = gpiod_edge_event_buffer_new(16);
      const int64_t now_us = [] {
        timespec ts{};
        clock_gettime(CLOCK_MONOTONIC, &ts);
        return int64_t{ts.tv_sec} * 1000000 + ts.tv_nsec / 1000;
      }();
      for (const size_t i : members) {
        const gpiod_line_value v =
            gpiod_line_request_get_value(request->request, buttons_[i].address.offset);
        buttons_[i].detector.reset(v == GPIOD_LINE_VALUE_ACTIVE, now_us);
      }
      requests_.push_back(std::move(request));
    }
  } catch (...) {
    free_configs();
    throw;
  }
  free_configs();
}

GpioButtons::~GpioButtons() = default;

std::vector<ButtonPress> GpioButtons::poll(int64_t now_us) {
  std::vector<ButtonPress> presses;
  for (size_t r = 0; r < requests_.size(); ++r) {
    Request& request = *requests_[r];
    while (gpiod_line_request_wait_edge_events(request.request, 0) > 0) {
      const int n = gpiod_line_request_read_edge_events(request.request, request.events, 16);
      if (n <= 0) break;
      for (int k = 0; k < n; ++k) {
        gpiod_edge_event* event =
            gpiod_edge_event_buffer_get_event(request.events, static_cast<unsigned long>(k));
        const unsigned offset = gpiod_edge_event_get_line_offset(event);
        // With active_low set on the line, a rising edge is a press whatever the wiring.
        const bool pressed = gpiod_edge_event_get_event_type(event) == GPIOD_EDGE_EVENT_RISING_EDGE;
        const auto t_us = static_cast<int64_t>(gpiod_edge_event_get_timestamp_ns(event) / 1000);
        for (size_t i = 0; i < buttons_.size(); ++i) {
          if (buttons_[i].request != r || buttons_[i].address.offset != offset) continue;
          if (const std::optional<Press> p = buttons_[i].detector.edge(pressed, t_us)) {
            presses.push_back({static_cast<int>(i), p->kind, p->t_us});
          }
        }
      }
    }
  }
  for (size_t i = 0; i < buttons_.size(); ++i) {
    if (const std::optional<Press> p = buttons_[i].detector.tick(now_us)) {
      presses.push_back({static_cast<int>(i), p->kind, p->t_us});
    }
  }
  return presses;
}

std::vector<int> GpioButtons::fds() const {
  std::vector<int> fds;
  for (const auto& r : requests_) fds.push_back(gpiod_line_request_get_fd(r->request));
  return fds;
}

std::string GpioButtons::describe() const {
  std::string d;
  for (const Button& b : buttons_) {
    d += (d.empty() ? "" : ", ") + b.key + " = " + fs::path(b.address.chip).filename().string() +
         ":" + std::to_string(b.address.offset) +
         (b.address.chip_label.empty() ? "" : " (" + b.address.chip_label + ")");
  }
  return d.empty() ? "no buttons" : d;
}

}  // namespace ostd::controls
