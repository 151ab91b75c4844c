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

void set_button_pressed(int line, bool pressed) {
  const fs::path pull = fs::path("/sys/devices/platform") / first_line(kSim / "dev_name") /
                        first_line(kSim / "bank0" / "chip_name") /
                        ("sim_gpio" + std::to_string(line)) / "pull";
  std::ofstream(pull) << (pressed ? "pull-down" : "pull-up");
}

void short_press(int line) {
  set_button_pressed(line, true);
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  set_button_pressed(line, false);
}

}  // namespace ostd::vm
