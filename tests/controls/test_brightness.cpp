// The brightness in steps: the overlay's intensity, the level kept across restarts, and
// the backlight class's files. The kernel's own backlight (a real driver's sysfs device)
// and PWM controller (pca9685 on i2c-stub, its registers read back) are in
// tests/vm/test_vm_buttons.cpp (`make vm-test`); here folders laid out like
// /sys/class/backlight and /sys/class/pwm stand in at that seam.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "daemon/common/error.hpp"
#include "daemon/controls/brightness.hpp"

namespace ostd::controls {
namespace {

namespace fs = std::filesystem;

std::string read(const fs::path& f) {
  std::ifstream in(f);
  std::string s;
  std::getline(in, s);
  return s;
}

class BrightnessTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() /
            ("ostd-brightness-" + std::to_string(::getpid()) + "-" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    fs::create_directories(root_ / "state");
    fs::create_directories(root_ / "backlight");
  }
  void TearDown() override { fs::remove_all(root_); }
  void add_backlight(const std::string& name, int max) {
    fs::create_directories(root_ / "backlight" / name);
    std::ofstream(root_ / "backlight" / name / "max_brightness") << max << "\n";
    std::ofstream(root_ / "backlight" / name / "brightness") << 0 << "\n";
  }
  config::BrightnessConfig config(const std::string& backlight = "none") {
    config::BrightnessConfig c;
    c.steps = 10;
    c.backlight = backlight;
    c.state_dir = root_ / "state";
    return c;
  }
  fs::path root_;
  std::ostringstream log_;
};

TEST_F(BrightnessTest, StartsAtDisplayBrightnessAndStepsTheOverlayWithinItsLevels) {
  Brightness b(config(), 0.25, log_, root_ / "backlight");
  EXPECT_EQ(b.overlay_intensity(), 0.25) << "as configured until a button changes it";
  EXPECT_EQ(b.level(), 3);
  b.step(+1);
  EXPECT_EQ(b.level(), 4);
  EXPECT_DOUBLE_EQ(b.overlay_intensity(), 0.4);
  for (int i = 0; i < 20; ++i) b.step(-1);
  EXPECT_EQ(b.level(), 1) << "never off: a dark box looks broken";
  for (int i = 0; i < 20; ++i) b.step(+1);
  EXPECT_EQ(b.level(), 10);
  EXPECT_EQ(b.overlay_intensity(), 1.0);
}

TEST_F(BrightnessTest, OffIsSetOverTheSocketOnlyAndKeptAcrossRestarts) {
  {
    Brightness b(config(), 1.0, log_, root_ / "backlight");
    b.set_level(0);
    EXPECT_EQ(b.overlay_intensity(), 0.0);
    b.step(-1);
    EXPECT_EQ(b.level(), 0) << "down from off must not light it";
  }
  EXPECT_EQ(read(root_ / "state" / "brightness"), "0/10");
  Brightness again(config(), 1.0, log_, root_ / "backlight");
  EXPECT_EQ(again.level(), 0);
  EXPECT_EQ(again.overlay_intensity(), 0.0);
  again.step(+1);
  EXPECT_EQ(again.level(), 1);
  again.set_level(42);
  EXPECT_EQ(again.level(), 10) << "clamped to the steps";
}

TEST_F(BrightnessTest, TheLevelIsKeptAcrossRestartsAndRescaledToNewSteps) {
  {
    Brightness b(config(), 1.0, log_, root_ / "backlight");
    b.step(-1);
    b.step(-1);
  }
  EXPECT_EQ(read(root_ / "state" / "brightness"), "8/10");
  Brightness again(config(), 1.0, log_, root_ / "backlight");
  EXPECT_EQ(again.level(), 8);
  EXPECT_DOUBLE_EQ(again.overlay_intensity(), 0.8);
  config::BrightnessConfig five = config();
  five.steps = 5;
  EXPECT_EQ(Brightness(five, 1.0, log_, root_ / "backlight").level(), 4);
}

TEST_F(BrightnessTest, ABrokenStateFileIsNamedAndTheStartUsed) {
  std::ofstream(root_ / "state" / "brightness") << "bright\n";
  Brightness b(config(), 0.5, log_, root_ / "backlight");
  EXPECT_EQ(b.level(), 5);
  EXPECT_NE(log_.str().find("is not \"LEVEL/STEPS\""), std::string::npos) << log_.str();
}

TEST_F(BrightnessTest, WithABacklightTheLevelGoesToItAndTheOverlayStaysFull) {
  add_backlight("panel", 4095);
  Brightness b(config("auto"), 1.0, log_, root_ / "backlight");
  ASSERT_TRUE(b.backlight());
  EXPECT_EQ(read(root_ / "backlight/panel/brightness"), "4095");
  b.step(-1);
  EXPECT_EQ(read(root_ / "backlight/panel/brightness"), "3686");  // 4095 × 9/10, rounded
  EXPECT_EQ(b.overlay_intensity(), 1.0);
}

TEST_F(BrightnessTest, AutoWithTwoBacklightsUsesTheOverlayAndSaysSo) {
  add_backlight("a", 10);
  add_backlight("b", 10);
  Brightness b(config("auto"), 1.0, log_, root_ / "backlight");
  EXPECT_FALSE(b.backlight());
  EXPECT_NE(log_.str().find("2 backlight devices"), std::string::npos) << log_.str();
}

TEST_F(BrightnessTest, ANamedBacklightThatIsNotThereIsAnError) {
  try {
    Brightness b(config("lcd0"), 1.0, log_, root_ / "backlight");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("brightness.backlight: no backlight device \"lcd0\""),
              std::string::npos)
        << e.what();
  }
}

// A controller laid out as the kernel's PWM class: pwmchipN with npwm, export and a
// device link named as the config names it; the channel folder as an export makes it.
fs::path add_pwm_chip(const fs::path& root, const std::string& chip, const std::string& device,
                      int channels) {
  fs::path dir = root / "pwm" / chip;
  fs::create_directories(root / "devices" / device);
  fs::create_directories(dir);
  fs::create_symlink(root / "devices" / device, dir / "device");
  std::ofstream(dir / "npwm") << channels << "\n";
  std::ofstream(dir / "export") << "";
  return dir;
}

void add_pwm_channel(const fs::path& chip, int channel) {
  const fs::path dir = chip / ("pwm" + std::to_string(channel));
  fs::create_directories(dir);
  for (const char* f : {"period", "duty_cycle", "enable"}) std::ofstream(dir / f) << "0\n";
}

TEST_F(BrightnessTest, WithAPwmChannelTheLevelSetsTheDutyCycleOfItsPeriod) {
  const fs::path chip = add_pwm_chip(root_, "pwmchip3", "1-0040", 16);
  add_pwm_channel(chip, 5);
  config::BrightnessConfig c = config();
  c.pwm = "1-0040:5";  // by the device's name, not the chip's number
  c.pwm_period_ns = 200000;
  Brightness b(c, 0.5, log_, root_ / "backlight", root_ / "pwm");
  ASSERT_TRUE(b.pwm());
  EXPECT_EQ(*b.pwm(), chip / "pwm5");
  EXPECT_EQ(read(chip / "pwm5" / "period"), "200000");
  EXPECT_EQ(read(chip / "pwm5" / "enable"), "1");
  EXPECT_EQ(read(chip / "pwm5" / "duty_cycle"), "100000");
  EXPECT_EQ(b.overlay_intensity(), 1.0) << "the light dims, not the overlay";
  b.step(+2);
  EXPECT_EQ(read(chip / "pwm5" / "duty_cycle"), "140000");
  b.set_level(0);
  EXPECT_EQ(read(chip / "pwm5" / "duty_cycle"), "0");
  EXPECT_NE(b.describe().find("pwm5 (period 200000 ns)"), std::string::npos) << b.describe();
}

TEST_F(BrightnessTest, APwmControllerOrChannelThatIsNotThereIsNamedWithWhatIs) {
  const fs::path chip = add_pwm_chip(root_, "pwmchip0", "fe20c000.pwm", 2);
  config::BrightnessConfig c = config();
  c.pwm = "1-0040:0";
  try {
    Brightness b(c, 1.0, log_, root_ / "backlight", root_ / "pwm");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("brightness.pwm = \"1-0040:0\": no PWM controller "
                                         "\"1-0040\" in " +
                                         (root_ / "pwm").string() +
                                         " (pwmchip0 (fe20c000.pwm, 2 channels))"),
              std::string::npos)
        << e.what();
  }
  c.pwm = "fe20c000.pwm:2";
  try {
    Brightness b(c, 1.0, log_, root_ / "backlight", root_ / "pwm");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("has 2 channels (0..1)"), std::string::npos) << e.what();
  }
  // A channel the export did not make (here nothing makes it) is named too.
  c.pwm = "pwmchip0:1";
  try {
    Brightness b(c, 1.0, log_, root_ / "backlight", root_ / "pwm");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("channel 1 of " + chip.string() +
                                         " is not there after its export"),
              std::string::npos)
        << e.what();
  }
  EXPECT_EQ(read(chip / "export"), "1") << "the channel was asked for";
}

}  // namespace
}  // namespace ostd::controls
