// The device tables of the config: [recovery], [exposure], [buttons], [brightness] and
// [recalibration] read into their structs, and each kind of mistake named with its line
// and what was expected.
#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "daemon/config/config_parser.hpp"

namespace ostd::config {
namespace {

std::vector<std::string> problems(std::string_view text) {
  std::vector<std::string> out;
  for (const Diagnostic& d : parse_config_text(text, "box.toml").problems) {
    out.push_back(d.to_string());
  }
  return out;
}

TEST(DeviceConfig, ReadsEveryDeviceTable) {
  const Parsed<Config> p = parse_config_text(R"(
    [recovery]
    attempts = 3
    interval_s = [0.25, 8]
    timeout_ms = 1500
    [exposure]
    mode = "manual"
    exposure_us = 8000
    gain = 4
    max_exposure_us = 12000
    white_target = 190
    white_limit = 240
    noise_floor = 8
    [buttons]
    brightness_up = "BRIGHTNESS_UP"
    brightness_down = "gpiochip0:1"
    recalibrate = "pinctrl-bcm2711:22"
    active_low = false
    bias = "pull-down"
    debounce_ms = 5
    long_press_ms = 1500
    [alarm]
    line = "gpiochip0:18"
    active_low = true
    [brightness]
    steps = 8
    backlight = "auto"
    state_dir = "/var/lib/ostd"
  )",
                                             "box.toml");
  ASSERT_TRUE(p.value) << (p.problems.empty() ? "" : p.problems.front().to_string());
  const Config& c = *p.value;
  EXPECT_EQ(c.alarm.line, "gpiochip0:18");
  EXPECT_TRUE(c.alarm.active_low);
  EXPECT_EQ(Config{}.alarm, (AlarmConfig{"", false})) << "no buzzer unless one is named";
  EXPECT_EQ(c.recovery.attempts, 3);
  EXPECT_EQ(c.recovery.interval_s, (std::array<double, 2>{0.25, 8}));
  EXPECT_EQ(c.recovery.timeout_ms, 1500);
  EXPECT_EQ(c.exposure.mode, "manual");
  EXPECT_EQ(c.exposure.exposure_us, 8000);
  EXPECT_EQ(c.exposure.gain, 4);
  EXPECT_EQ(c.exposure.max_exposure_us, 12000);
  EXPECT_EQ(c.exposure.white_target, 190);
  EXPECT_EQ(c.exposure.white_limit, 240);
  EXPECT_EQ(c.exposure.noise_floor, 8);
  EXPECT_EQ(c.buttons.brightness_up, "BRIGHTNESS_UP");
  EXPECT_EQ(c.buttons.brightness_down, "gpiochip0:1");
  EXPECT_EQ(c.buttons.recalibrate, "pinctrl-bcm2711:22");
  EXPECT_FALSE(c.buttons.active_low);
  EXPECT_EQ(c.buttons.bias, "pull-down");
  EXPECT_EQ(c.buttons.debounce_ms, 5);
  EXPECT_EQ(c.buttons.long_press_ms, 1500);
  EXPECT_EQ(c.brightness.steps, 8);
  EXPECT_EQ(c.brightness.backlight, "auto");
  EXPECT_EQ(c.brightness.state_dir, "/var/lib/ostd");
}

TEST(DeviceConfig, EachMistakeIsNamedWithItsLine) {
  EXPECT_EQ(problems("[recovery]\nattempts = 0\n"),
            std::vector<std::string>{"box.toml:2: recovery.attempts: expected an integer from 1 to "
                                     "1000, got 0"});
  EXPECT_EQ(problems("[recovery]\ninterval_s = [5, 1]\n"),
            std::vector<std::string>{"box.toml:2: recovery.interval_s: expected [first, longest] "
                                     "with longest >= first, got [5, 1]"});
  EXPECT_EQ(problems("[exposure]\nmode = \"auto\"\n"),
            std::vector<std::string>{"box.toml:2: exposure.mode: expected one of marker, manual, "
                                     "camera, got \"auto\""});
  EXPECT_EQ(problems("[exposure]\nwhite_target = 250\n"),
            std::vector<std::string>{"box.toml: exposure.white_target: must be below "
                                     "exposure.white_limit (245)"});
  EXPECT_EQ(
      problems("[buttons]\nbias = \"pullup\"\n"),
      std::vector<std::string>{"box.toml:2: buttons.bias: expected one of pull-up, pull-down, "
                               "disabled, as-is, got \"pullup\" (did you mean \"pull-up\"?)"});
  EXPECT_EQ(problems("[buttons]\nrecalibrate = 17\n").size(), 1u);
  EXPECT_EQ(
      problems("[alarm]\nline = 18\n"),
      std::vector<std::string>{"box.toml:2: alarm.line: expected a GPIO line name, or "
                               "CHIP:OFFSET like \"gpiochip0:18\" (\"\" = no buzzer), got 18"});
  EXPECT_EQ(problems("[alarm]\nbuzzer = \"X\"\n").size(), 1u);
  EXPECT_EQ(problems("[brightness]\nbacklight = \"/sys/class/backlight/x\"\n"),
            std::vector<std::string>{"box.toml:2: brightness.backlight: expected a device name in "
                                     "/sys/class/backlight, not a path, got "
                                     "\"/sys/class/backlight/x\""});
  EXPECT_EQ(problems("[brightness]\npwm = \"pwmchip0\"\n"),
            std::vector<std::string>{
                "box.toml:2: brightness.pwm: expected \"CHIP:CHANNEL\", CHIP a PWM controller's "
                "device name (e.g. \"fe20c000.pwm\") or pwmchipN, CHANNEL its channel number "
                "(\"\" = none), got \"pwmchip0\""});
  EXPECT_EQ(problems("[brightness]\nbacklight = \"auto\"\npwm = \"1-0040:0\"\n"),
            std::vector<std::string>{
                "box.toml:3: brightness.pwm: a PWM channel and a backlight (brightness.backlight = "
                "\"auto\") cannot both be the light; set one of them"});
  EXPECT_EQ(problems("[brightness]\npwm_period_ns = 10\n").size(), 1u);
  EXPECT_TRUE(problems("[brightness]\npwm = \"fe20c000.pwm:1\"\npwm_period_ns = 50000\n").empty());
  EXPECT_EQ(
      problems("[brightness]\nstate_dir = \"state\"\n"),
      std::vector<std::string>{"box.toml:2: brightness.state_dir: expected an absolute folder "
                               "(\"\" = $STATE_DIRECTORY), got \"state\""});
  EXPECT_EQ(problems("[buttons]\nlong_press = 2\n"),
            std::vector<std::string>{"box.toml:2: buttons.long_press: unknown key; did you mean "
                                     "buttons.long_press_ms?"});
}

TEST(DeviceConfig, ReadsTheRecalibrationTableAndNamesItsMistakes) {
  const Parsed<Config> p = parse_config_text(R"(
    [recalibration]
    targets_px = [[10, 20], [100, 20], [200, 20], [10, 200], [100, 200], [200, 200]]
    max_rms_px = 1.5
    point_mm = [0.0, -50.0, 21.0]
  )",
                                             "box.toml");
  ASSERT_TRUE(p.value) << (p.problems.empty() ? "" : p.problems.front().to_string());
  const RecalibrationConfig& r = p.value->recalibration;
  ASSERT_EQ(r.targets_px.size(), 6u);
  EXPECT_EQ(r.targets_px[3], (std::array<int, 2>{10, 200}));
  EXPECT_EQ(r.max_rms_px, 1.5);
  EXPECT_EQ(r.point_mm, (std::array<double, 3>{0.0, -50.0, 21.0}));

  const auto one = [](std::string_view text, const std::string& expected) {
    const std::vector<std::string> found = problems(text);
    ASSERT_EQ(found.size(), 1u) << text;
    EXPECT_NE(found[0].find(expected), std::string::npos) << found[0];
  };
  one("[recalibration]\ntargets_px = [[1, 2], [3, 4]]\n",
      "box.toml:2: recalibration.targets_px: expected an array of at least 6 crosshair pixels");
  one("[recalibration]\ntargets_px = [[1,2],[3,4],[5,6],[7,8],[9,10],[11, 2.5]]\n",
      "box.toml:2: recalibration.targets_px[5][1]: expected an integer");
  one("[recalibration]\ntargets_px = [[1,2],[3,4],[5,6],[7,8],[9,10],[11]]\n",
      "recalibration.targets_px[5]: expected a pixel [u, v] (two integers)");
  one("[recalibration]\nmax_rms_px = 0\n", "box.toml:2: recalibration.max_rms_px: expected");
  one("[recalibration]\npoint_mm = [0, 0]\n",
      "box.toml:2: recalibration.point_mm: expected an array of 3 numbers [x, y, z]");
}

TEST(BoardConfigs, EveryBoardsConfigIsValid) {
  for (const char* board : {"qemu", "qemu-amd64", "rpi4"}) {
    const std::filesystem::path file =
        std::filesystem::path(OSTD_SOURCE_DIR) / "board" / board / "ostd.toml";
    const Parsed<Config> p = parse_config_file(file);
    EXPECT_TRUE(p.value) << file;
    for (const Diagnostic& d : p.problems) ADD_FAILURE() << d.to_string();
  }
  const Parsed<Config> qemu =
      parse_config_file(std::filesystem::path(OSTD_SOURCE_DIR) / "board/qemu/ostd.toml");
  ASSERT_TRUE(qemu.value);
  EXPECT_EQ(qemu.value->buttons.recalibrate, "RECALIBRATE") << "the line guest-tests.sh names";
  EXPECT_EQ(qemu.value->alarm.line, "BUZZER") << "the line guest-tests.sh names";
}

}  // namespace
}  // namespace ostd::config
