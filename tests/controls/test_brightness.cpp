// The brightness in steps: the overlay's intensity, the level kept across restarts, and
// the backlight class's files. The kernel's own backlight (a real driver's sysfs device)
// is in tests/vm/test_vm_buttons.cpp (`make vm-test`); here a folder laid out like
// /sys/class/backlight stands in at that seam.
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

}  // namespace
}  // namespace ostd::controls
