// The nerve alarm's buzzer on a gpio-sim line, in the guest: the line found by name and
// as CHIP:OFFSET, requested as an output that starts inactive, driven on and off (read
// back through gpio-sim's sysfs value of the line, which is what the pin would carry),
// active low inverting it, released inactive, and a line already held refused by name.
// guest-tests.sh names offset 3 of the chip "ostd-buttons" BUZZER.
#include <filesystem>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "daemon/common/error.hpp"
#include "daemon/controls/alarm_output.hpp"
#include "tests/vm/gpio_sim.hpp"
#include "tests/vm/guest_support.hpp"

namespace ostd::vm {
namespace {

namespace fs = std::filesystem;
using controls::AlarmOutput;

constexpr int kBuzzerOffset = 3;

class GpioSimAlarm : public ::testing::Test {
 protected:
  void SetUp() override {
    if (gpio_sim_chip().empty())
      GTEST_SKIP() << "no gpio-sim chip (run in the guest: make vm-test)";
  }
  static config::AlarmConfig line(const std::string& spec, bool active_low = false) {
    config::AlarmConfig c;
    c.line = spec;
    c.active_low = active_low;
    return c;
  }
};

TEST_F(GpioSimAlarm, TheBuzzerFollowsTheAlarmAndIsSilentAtStartAndEnd) {
  {
    AlarmOutput buzzer(line("BUZZER"));
    EXPECT_EQ(
        buzzer.describe().rfind(
            "alarm.line = BUZZER (" + fs::path(gpio_sim_chip()).filename().string() + ":3", 0),
        0u)
        << buzzer.describe();
    EXPECT_EQ(gpio_sim_value(kBuzzerOffset), 0) << "silent from the request on";
    buzzer.set(true);
    EXPECT_TRUE(buzzer.on());
    EXPECT_EQ(gpio_sim_value(kBuzzerOffset), 1);
    buzzer.set(true);  // no change, no write
    EXPECT_EQ(gpio_sim_value(kBuzzerOffset), 1);
    buzzer.set(false);
    EXPECT_EQ(gpio_sim_value(kBuzzerOffset), 0);
    buzzer.set(true);
  }
  // Released while on: driven inactive first. gpio-sim then holds the line at its pull,
  // which is down (0) unless a test pulled it up.
  EXPECT_EQ(gpio_sim_value(kBuzzerOffset), 0) << "a daemon that stops leaves it silent";

  const std::string by_offset = fs::path(gpio_sim_chip()).filename().string() + ":3";
  AlarmOutput inverted(line(by_offset, /*active_low=*/true));
  EXPECT_EQ(gpio_sim_value(kBuzzerOffset), 1) << "active low: inactive is high";
  inverted.set(true);
  EXPECT_EQ(gpio_sim_value(kBuzzerOffset), 0);
  inverted.set(false);
  EXPECT_EQ(gpio_sim_value(kBuzzerOffset), 1);
}

TEST_F(GpioSimAlarm, ALineAlreadyHeldIsRefusedAndTheDaemonGoesOnWithout) {
  AlarmOutput first(line("BUZZER"));
  try {
    AlarmOutput second(line("BUZZER"));
    FAIL() << "the same line was requested twice";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("alarm.line: cannot request "), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("(another program holds it)"), std::string::npos)
        << e.what();
  }
  std::ostringstream log;
  EXPECT_EQ(controls::open_alarm_output(line("BUZZER"), log), nullptr);
  EXPECT_NE(log.str().find("; the nerve alarm is on the display only"), std::string::npos)
      << log.str();
}

}  // namespace
}  // namespace ostd::vm
