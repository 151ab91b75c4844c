#include "tests/vm/gpio_sim.hpp"

#include "tests/vm/guest_support.hpp"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

namespace ostd::vm {
namespace {

namespace fs = std::filesystem;

const fs::path kSim = "/sys/kernel/config/gpio-sim/ostd-buttons";

}  // namespace

std::string gpio_sim_chip() {
  const std::string name = first_line(kSim / "bank0" / "chip_name");
  return name.empty() ? "" : "/dev/" + name;
}

namespace {

fs::path line_folder(int line) {
  return fs::path("/sys/devices/platform") / first_line(kSim / "dev_name") /
         first_line(kSim / "bank0" / "chip_name") / ("sim_gpio" + std::to_string(line));
}

}  // namespace

void set_button_pressed(int line, bool pressed) {
  std::ofstream(line_folder(line) / "pull") << (pressed ? "pull-down" : "pull-up");
}

int gpio_sim_value(int line) {
  const std::string v = first_line(line_folder(line) / "value");
  return v == "1" ? 1 : v == "0" ? 0 : -1;
}

void short_press(int line) {
  set_button_pressed(line, true);
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  set_button_pressed(line, false);
}

}  // namespace ostd::vm
