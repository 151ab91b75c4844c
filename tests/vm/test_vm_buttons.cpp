// Buttons on gpio-sim lines and the brightness on a kernel backlight device, in the guest:
// lines found by name and by chip and offset, short and long presses and contact bounce
// through libgpiod's edge events, and the daemon stepping the backlight (a real driver,
// arcxcnn_bl, on i2c-stub's simulated SMBus, down to the chip's register) or the
// overlay's intensity on a press, and keeping the level across a restart.
// guest-tests.sh makes the gpio-sim chip "ostd-buttons" with lines BRIGHTNESS_UP,
// BRIGHTNESS_DOWN and RECALIBRATE, and binds the backlight.
#include <fcntl.h>
#include <linux/i2c-dev.h>
#include <linux/i2c.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"
#include "daemon/controls/gpio_buttons.hpp"
#include "daemon/sessions/session_file.hpp"
#include "tests/e2e/ostd_process.hpp"
#include "tests/vm/gpio_sim.hpp"
#include "tests/vm/guest_support.hpp"

namespace ostd::vm {
namespace {

namespace fs = std::filesystem;
using controls::ButtonPress;
using controls::GpioButtons;
using controls::PressKind;

const fs::path kBacklight = "/sys/class/backlight/arctic_bl";

std::string sim_chip() {
  return gpio_sim_chip();
}

void set_pressed(int line, bool pressed) {
  set_button_pressed(line, pressed);
}

class GpioSim : public ::testing::Test {
 protected:
  void SetUp() override {
    if (sim_chip().empty()) GTEST_SKIP() << "no gpio-sim chip (run in the guest: make vm-test)";
    for (int line = 0; line < 3; ++line) set_pressed(line, false);
  }
  std::vector<ButtonPress> presses_until(GpioButtons& b, size_t count, double timeout_s) {
    std::vector<ButtonPress> all;
    wait_until(
        [&] {
          for (const ButtonPress& p : b.poll(monotonic_us())) all.push_back(p);
          return all.size() >= count;
        },
        timeout_s);
    return all;
  }
};

TEST_F(GpioSim, LinesAreFoundByNameAndByChipAndOffset) {
  const controls::LineAddress down =
      controls::find_line("BRIGHTNESS_DOWN", "buttons.brightness_down");
  EXPECT_EQ(down.chip, sim_chip());
  EXPECT_EQ(down.offset, 1u);
  EXPECT_EQ(down.chip_label, "ostd-buttons");
  const std::string chip = fs::path(sim_chip()).filename().string();
  EXPECT_EQ(controls::find_line(chip + ":2", "k").offset, 2u);
  EXPECT_EQ(controls::find_line("ostd-buttons:2", "k").chip, sim_chip()) << "by the chip's label";
  try {
    controls::find_line("VOLUME_UP", "buttons.brightness_up");
    FAIL() << "found a line that is not there";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("buttons.brightness_up: no GPIO line named \"VOLUME_UP\" "
                                         "on " +
                                         sim_chip() + " (ostd-buttons)"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(controls::find_line(chip + ":8", "k"), Error) << "the bank has 8 lines";
}

TEST_F(GpioSim, ShortPressesLongPressesAndBounceFromEdgeEvents) {
  config::ButtonsConfig cfg;
  cfg.long_press_ms = 600;
  GpioButtons buttons({{"buttons.brightness_up", "BRIGHTNESS_UP"},
                       {"buttons.brightness_down", "BRIGHTNESS_DOWN"},
                       {"buttons.recalibrate", "RECALIBRATE"}},
                      cfg);
  EXPECT_TRUE(buttons.poll(monotonic_us()).empty()) << "nothing pressed yet";

  set_pressed(0, true);
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  set_pressed(0, false);
  std::vector<ButtonPress> p = presses_until(buttons, 1, 10);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0].button, 0);
  EXPECT_EQ(p[0].kind, PressKind::kShort);

  // Held: the long press comes while it is still down, and the release adds nothing.
  set_pressed(2, true);
  p = presses_until(buttons, 1, 10);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0].button, 2);
  EXPECT_EQ(p[0].kind, PressKind::kLong);
  set_pressed(2, false);
  EXPECT_TRUE(presses_until(buttons, 1, 1.0).empty());

  // Contact bounce: three edges within a few milliseconds, then held; one short press.
  set_pressed(1, true);
  set_pressed(1, false);
  set_pressed(1, true);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  set_pressed(1, false);
  p = presses_until(buttons, 2, 2.0);
  ASSERT_EQ(p.size(), 1u) << "the bounce is one press";
  EXPECT_EQ(p[0].button, 1);
  EXPECT_EQ(p[0].kind, PressKind::kShort);
}

// The chip's brightness register as the stub holds it, through i2c-dev.
int backlight_register_msb() {
  for (const auto& e : fs::directory_iterator("/sys/bus/i2c/devices")) {
    if (first_line(e.path() / "name") != "SMBus stub driver") continue;
    const std::string dev = "/dev/" + e.path().filename().string();
    const int fd = ::open(dev.c_str(), O_RDWR | O_CLOEXEC);
    if (fd < 0) return -1;
    int value = -1;
    // Forced: the address is in use by the backlight driver, which is the point.
    if (::ioctl(fd, I2C_SLAVE_FORCE, 0x5a) == 0) {
      i2c_smbus_data data{};
      i2c_smbus_ioctl_data args{I2C_SMBUS_READ, 0x08, I2C_SMBUS_BYTE_DATA, &data};
      if (::ioctl(fd, I2C_SMBUS, &args) == 0) value = data.byte;
    }
    ::close(fd);
    return value;
  }
  return -1;
}

class DaemonButtons : public GpioSim {
 protected:
  void SetUp() override {
    GpioSim::SetUp();
    if (IsSkipped()) return;
    dir_ = test::make_temp_dir(::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_ / "state");
  }
  void TearDown() override {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  fs::path config(const std::string& backlight) {
    const fs::path cfg = test::source_config_dir();
    fs::path file = dir_ / "ostd.toml";
    test::write_file(file,
                     "calibration = \"" + (cfg / "calibration/paper-device.yaml").string() +
                         "\"\ncase = \"" + (cfg / "cases/example/case.toml").string() +
                         "\"\n[camera]\nloop = true\n[sim]\npath = \"static\"\n"
                         "[display]\npng = \"" +
                         (dir_ / "display.png").string() +
                         "\"\npng_every = 1\n"
                         "[buttons]\nbrightness_up = \"BRIGHTNESS_UP\"\n"
                         "brightness_down = \"BRIGHTNESS_DOWN\"\nrecalibrate = \"RECALIBRATE\"\n"
                         "long_press_ms = 600\n"
                         "[brightness]\nbacklight = \"" +
                         backlight + "\"\nstate_dir = \"" + (dir_ / "state").string() + "\"\n");
    return file;
  }
  void press(int line) { short_press(line); }
  double picture_sum() {
    const cv::Mat m = cv::imread((dir_ / "display.png").string(), cv::IMREAD_COLOR);
    return m.empty() ? 0.0 : cv::sum(m)[0] + cv::sum(m)[1] + cv::sum(m)[2];
  }
  fs::path dir_;
};

TEST_F(DaemonButtons, APressStepsTheBacklightDownToItsRegisterAndTheLevelSurvivesARestart) {
  if (!fs::exists(kBacklight)) GTEST_SKIP() << "no backlight device";
  const fs::path cfg = config("arctic_bl");
  {
    test::BackgroundOstd ostd({"run", "--config", cfg.string()}, dir_ / "stderr1.txt");
    size_t at = ostd.wait_for_stderr("ostd: [0-9.]+ fps", 180);
    ASSERT_NE(at, std::string::npos) << ostd.err();
    EXPECT_EQ(first_line(kBacklight / "brightness"), "4095") << "display.brightness 1.0";
    press(1);
    at = ostd.wait_for_stderr(
        "ostd: button brightness down \\(short press\\): brightness 9/10 on " + kBacklight.string(),
        30, at);
    ASSERT_NE(at, std::string::npos) << ostd.err();
    EXPECT_EQ(first_line(kBacklight / "brightness"), "3686");
    EXPECT_EQ(backlight_register_msb(), 3686 >> 4) << "the chip's brightness register";
    EXPECT_EQ(first_line(dir_ / "state" / "brightness"), "9/10");
    set_pressed(2, true);
    at = ostd.wait_for_stderr("ostd: recalibration started by the button \\(long press\\)", 30, at);
    set_pressed(2, false);
    ASSERT_NE(at, std::string::npos) << ostd.err();
    EXPECT_EQ(ostd.terminate(60), 0) << ostd.err();
  }
  std::ofstream(kBacklight / "brightness") << "100\n";  // someone else changed it meanwhile
  test::BackgroundOstd again({"run", "--config", cfg.string()}, dir_ / "stderr2.txt");
  ASSERT_NE(again.wait_for_stderr("ostd: [0-9.]+ fps", 180), std::string::npos) << again.err();
  EXPECT_EQ(first_line(kBacklight / "brightness"), "3686") << "the kept level, set at start";
  EXPECT_EQ(again.terminate(60), 0) << again.err();
}

TEST_F(DaemonButtons, WithoutABacklightAPressDimsTheOverlay) {
  fs::path cfg = config("none");
  // Recorded: the press is one of the session's events.
  test::write_file(
      cfg, test::read_file(cfg) + "[session]\ndir = \"" + (dir_ / "sessions").string() + "\"\n");
  test::BackgroundOstd ostd({"run", "--config", cfg.string()}, dir_ / "stderr.txt");
  size_t at = ostd.wait_for_stderr("ostd: [0-9.]+ fps", 180);
  ASSERT_NE(at, std::string::npos) << ostd.err();
  const double before = picture_sum();
  ASSERT_GT(before, 0.0) << "the case is drawn";
  press(1);
  at = ostd.wait_for_stderr("brightness 9/10 on the overlay's intensity", 30, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();
  // The marker stands still, so the next pictures differ from the first by brightness only.
  at = ostd.wait_for_stderr("ostd: [0-9.]+ fps", 30, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();
  const double after = picture_sum();
  EXPECT_NEAR(after / before, 0.9, 0.02);
  EXPECT_EQ(ostd.terminate(60), 0) << ostd.err();
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir_ / "sessions")) files.push_back(e.path());
  ASSERT_EQ(files.size(), 1u);
  const sessions::RecordedSession session = sessions::read_session(files.front());
  std::vector<std::string> presses;
  for (const sessions::SessionEvent& e : session.events)
    if (e.kind == "press") presses.push_back(e.detail);
  ASSERT_EQ(presses.size(), 1u);
  EXPECT_EQ(presses[0].rfind(
                "brightness down (short press): brightness 9/10 on the overlay's intensity", 0),
            0u)
      << presses[0];
}

}  // namespace
}  // namespace ostd::vm
