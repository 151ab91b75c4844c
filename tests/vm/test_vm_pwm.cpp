// The brightness on a PWM channel, in the guest: the PCA9685 driver of the kernel
// (unpatched, built by prepare-kernel.sh) on i2c-stub's simulated SMBus stands for the
// microdisplay's LED driver. The channel is found by the controller's device name, not
// its pwmchipN number, exported, given its period, and each level's duty cycle reaches
// the chip's registers, read back through i2c-dev.
#include <fcntl.h>
#include <linux/i2c-dev.h>
#include <linux/i2c.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "daemon/common/error.hpp"
#include "daemon/controls/brightness.hpp"
#include "tests/e2e/ostd_process.hpp"
#include "tests/vm/guest_support.hpp"

namespace ostd::vm {
namespace {

namespace fs = std::filesystem;

// The PCA9685's i2c device ("N-0040") on the stub's bus, or "".
std::string pca9685_device() {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator("/sys/bus/i2c/devices", ec)) {
    if (first_line(e.path() / "name") == "pca9685") return e.path().filename().string();
  }
  return "";
}

// A register of the chip as the stub holds it: what the driver wrote, not what it thinks.
int chip_register(const std::string& device, int reg) {
  const std::string bus = device.substr(0, device.find('-'));
  const int fd = ::open(("/dev/i2c-" + bus).c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0) return -1;
  int value = -1;
  // Forced: the address is in use by the PWM driver, which is the point.
  if (::ioctl(fd, I2C_SLAVE_FORCE, 0x40) == 0) {
    i2c_smbus_data data{};
    i2c_smbus_ioctl_data args{I2C_SMBUS_READ, static_cast<uint8_t>(reg), I2C_SMBUS_BYTE_DATA,
                              &data};
    if (::ioctl(fd, I2C_SMBUS, &args) == 0) value = data.byte;
  }
  ::close(fd);
  return value;
}

// Channel 0's "off" count, of 4096 (LED0_OFF_L and _H, registers 0x08 and 0x09; bit 4 of
// _H is the full-off bit).
int led0_off(const std::string& device) {
  return chip_register(device, 0x08) | (chip_register(device, 0x09) << 8);
}

class PwmBrightness : public ::testing::Test {
 protected:
  void SetUp() override {
    device_ = pca9685_device();
    if (device_.empty()) GTEST_SKIP() << "no pca9685 on i2c-stub (run in the guest: make vm-test)";
    dir_ = test::make_temp_dir(::testing::UnitTest::GetInstance()->current_test_info()->name());
  }
  void TearDown() override {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  std::string device_;
  fs::path dir_;
};

TEST_F(PwmBrightness, EachLevelReachesTheChipsRegistersThroughThePwmClass) {
  config::BrightnessConfig c;
  c.steps = 10;
  c.pwm = device_ + ":0";
  c.pwm_period_ns = 1000000;  // 1 kHz: the PCA9685's prescaler 25 MHz / (4096 × 1 kHz) − 1 = 5
  c.state_dir = dir_;
  std::ostringstream log;
  controls::Brightness b(c, 1.0, log);
  ASSERT_TRUE(b.pwm()) << log.str();
  EXPECT_EQ(first_line(*b.pwm() / "period"), "1000000");
  EXPECT_EQ(first_line(*b.pwm() / "enable"), "1");
  EXPECT_EQ(chip_register(device_, 0xfe), 5) << "the prescaler";
  EXPECT_EQ(chip_register(device_, 0x07), 0x10) << "10/10: the full-on bit of LED0_ON_H";

  b.step(-1);
  EXPECT_EQ(first_line(*b.pwm() / "duty_cycle"), "900000");
  EXPECT_EQ(led0_off(device_), 3687) << "ceil(4096 × 0.9)";
  EXPECT_EQ(chip_register(device_, 0x07), 0) << "full-on cleared";
  b.set_level(3);
  EXPECT_EQ(led0_off(device_), 1229) << "ceil(4096 × 0.3)";
  b.set_level(0);
  EXPECT_EQ(chip_register(device_, 0x09) & 0x10, 0x10) << "off: the full-off bit";
  EXPECT_EQ(first_line(dir_ / "brightness"), "0/10");
}

TEST_F(PwmBrightness, APeriodTheControllerCannotMakeIsRefusedWithTheKernelsReason) {
  config::BrightnessConfig c;
  c.pwm = device_ + ":1";
  c.pwm_period_ns = 100000;  // 10 kHz: over the PCA9685's 1526 Hz
  std::ostringstream log;
  try {
    controls::Brightness b(c, 1.0, log);
    FAIL() << "a period the chip cannot make was taken";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/pwm1/period to 100000: Invalid argument (a period the "
                                         "controller cannot make? set brightness.pwm_period_ns)"),
              std::string::npos)
        << e.what();
  }
}

TEST_F(PwmBrightness, TheDaemonStartsOnThePwmChannelNamedByItsDevice) {
  const fs::path cfg = test::source_config_dir();
  const fs::path file = dir_ / "ostd.toml";
  test::write_file(file, "calibration = \"" + (cfg / "calibration/paper-device.yaml").string() +
                             "\"\ncase = \"" + (cfg / "cases/example/case.toml").string() +
                             "\"\n[camera]\nloop = true\n[sim]\npath = \"static\"\n"
                             "[display]\nbrightness = 0.5\n[brightness]\npwm = \"" +
                             device_ + ":2\"\nstate_dir = \"" + dir_.string() + "\"\n");
  const test::ProcessResult r =
      test::run_ostd({"run", "--config", file.string(), "--frames", "3"}, 300);
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("brightness 5/10 on /sys/class/pwm/pwmchip"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("/pwm2 (period 1000000 ns)"), std::string::npos) << r.err;
  // Channel 2's off count (LED2_OFF_L/H at 0x10/0x11): half of 4096.
  EXPECT_EQ(chip_register(device_, 0x10) | (chip_register(device_, 0x11) << 8), 2048);
}

}  // namespace
}  // namespace ostd::vm
