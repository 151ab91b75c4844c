// The guided recalibration in the guest: the daemon reads vivid's looped capture, a long
// press of the gpio-sim RECALIBRATE line starts it, and for each target the test moves
// the marker in vivid's picture to where the scripted wearer's eye sees the marked point
// on the crosshair (tests/recalibration/wearer_model.hpp), then presses briefly. The run
// ends accepted, stored in the calibration store and taken by the running daemon.
#include <filesystem>
#include <mutex>
#include <regex>
#include <string>

#include <gtest/gtest.h>

#include "daemon/calibration/calibration_file.hpp"
#include "tests/e2e/ostd_process.hpp"
#include "tests/recalibration/wearer_model.hpp"
#include "tests/vm/gpio_sim.hpp"
#include "tests/vm/guest_support.hpp"
#include "tests/vm/vivid.hpp"

namespace ostd::vm {
namespace {

namespace fs = std::filesystem;
constexpr int kRecalibrate = 2;  // the RECALIBRATE line's offset

TEST(VividRecalibration, ALongPressAndAPressPerTargetCompleteARecalibration) {
  const std::optional<VividNodes> nodes = vivid_or_none(0);
  if (!nodes) GTEST_SKIP() << "no vivid (run in the guest: make vm-test)";
  if (gpio_sim_chip().empty()) GTEST_SKIP() << "no gpio-sim chip (run in the guest)";
  for (int line = 0; line < 3; ++line) set_button_pressed(line, false);

  const test::Wearer wearer;
  std::mutex mutex;
  Eigen::Matrix4d pose = wearer.head_pose(Eigen::Vector2d(215, 120), 400);
  loop_hdmi(*nodes, 0, 640, 480);
  LoopWriter writer(*nodes, 640, 480, 2);
  writer.render_with([&] {
    std::lock_guard lock(mutex);
    return marker_picture(pose);
  });

  const fs::path dir = test::make_temp_dir("vm-recalibration");
  fs::create_directories(dir / "calibration");
  const fs::path calibration = dir / "calibration" / "current.yaml";
  fs::copy_file(test::source_config_dir() / "calibration" / "paper-device.yaml", calibration);
  const fs::path config =
      write_v4l2_config(dir, nodes->capture, "",
                        "[exposure]\nmode = \"camera\"\n[buttons]\nrecalibrate = \"RECALIBRATE\"\n"
                        "long_press_ms = 600\n");
  // The store is written to: the calibration is a copy of the shipped one.
  std::string text = test::read_file(config);
  const std::string shipped =
      (test::source_config_dir() / "calibration/paper-device.yaml").string();
  text.replace(text.find(shipped), shipped.size(), calibration.string());
  test::write_file(config, text);

  test::BackgroundOstd ostd({"run", "--config", config.string()}, dir / "stderr.txt");
  std::size_t at = ostd.wait_for_stderr("ostd: [0-9.]+ fps \\| tracking", 180);
  ASSERT_NE(at, std::string::npos) << ostd.err();

  set_button_pressed(kRecalibrate, true);
  at = ostd.wait_for_stderr("ostd: recalibration started by the button \\(long press\\)", 30, at);
  set_button_pressed(kRecalibrate, false);
  ASSERT_NE(at, std::string::npos) << ostd.err();

  const std::vector<Eigen::Vector2i> targets = {{54, 60},   {161, 60},  {269, 60},  {376, 60},
                                                {376, 180}, {269, 180}, {161, 180}, {54, 180}};
  for (std::size_t k = 0; k < targets.size(); ++k) {
    {
      std::lock_guard lock(mutex);
      pose = wearer.head_pose(targets[k].cast<double>(), k % 2 == 0 ? test::kNearMm : test::kFarMm);
    }
    // The new picture is in vivid's loop once a few buffers went out with it; a status
    // line after that means a second of the daemon's frames showed it.
    const uint64_t written = writer.written();
    ASSERT_TRUE(wait_until([&] { return writer.written() >= written + 4; }, 30)) << writer.error();
    at = ostd.wait_for_stderr("ostd: [0-9.]+ fps \\| tracking", 60, at);
    ASSERT_NE(at, std::string::npos) << "target " << k + 1 << ": " << ostd.err();
    short_press(kRecalibrate);
    const std::string which = "target " + std::to_string(k + 1) + " of 8 at \\(" +
                              std::to_string(targets[k].x()) + ", " +
                              std::to_string(targets[k].y()) + "\\) confirmed by the button";
    at = ostd.wait_for_stderr("ostd: recalibration " + which, 30, at);
    ASSERT_NE(at, std::string::npos) << ostd.err();
  }
  at = ostd.wait_for_stderr("ostd: recalibration accepted: RMS [0-9.]+ px", 30, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();
  at = ostd.wait_for_stderr(
      "ostd: calibration reloaded from " +
          std::regex_replace(calibration.string(), std::regex(R"([.^$|()\[\]{}*+?\\])"), R"(\$&)") +
          " \\(method spaam-guided",
      30, at);
  EXPECT_NE(at, std::string::npos) << "taken by the running daemon: " << ostd.err();
  const calibration::CalibrationRecord record = calibration::load_calibration_record(calibration);
  EXPECT_EQ(record.method, "spaam-guided");
  ASSERT_TRUE(record.rms_px);
  EXPECT_LT(*record.rms_px, 2.5);
  EXPECT_EQ(ostd.terminate(60), 0) << ostd.err();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace ostd::vm
