// ostd's exposure loop on a V4L2 device's own controls, in the guest. vivid's loop copies
// the output picture unchanged and its brightness and contrast act only on its test
// pattern, so the scene written into the output plays the sensor: each picture is the
// marker under a bright light (1.3× the well-exposed level) times the Gain control as it
// is set on the capture device at that moment. What the loop does therefore goes
// through the real ioctls (its automatic gain turned off, its gain set and read back)
// and really changes the picture the daemon's capture receives. Each picture also
// carries the gain it was made with in its first pixels, as a camera's frame metadata
// would: under TCG the writer thread may lag the loop by many frames, and a frame made
// before the last change is not fed to the loop (a real camera's lag of a frame or two is
// what the loop's own settling is for).
#include <gtest/gtest.h>

#include <sstream>

#include <opencv2/core.hpp>

#include "daemon/calibration/calibration_file.hpp"
#include "daemon/capture/v4l2_source.hpp"
#include "daemon/exposure/marker_exposure.hpp"
#include "daemon/tracking/marker_tracker.hpp"
#include "tests/e2e/ostd_process.hpp"
#include "tests/vm/guest_support.hpp"

namespace ostd::vm {
namespace {

// vivid's Gain is 0..255; 100 stands for the sensor's unity gain here.
constexpr double kUnityGain = 100.0;
constexpr double kBrightLight = 1.3;

TEST(VividExposure, TheLoopSetsTheDevicesGainUntilTheMarkersWhiteIsBelowSaturation) {
  const auto n = vivid_or_none(0);
  if (!n) GTEST_SKIP() << "no vivid instance 0 (run in the guest: make vm-test)";
  loop_hdmi(*n, 0, 640, 480);
  const V4l2Node control(n->capture);
  LoopWriter writer(*n, 640, 480, 2);
  const Eigen::Matrix4d pose = marker_pose();
  writer.render_with([&] {
    const bool automatic = control.get_control("Gain, Automatic") != 0;
    const double gain = automatic ? kUnityGain : control.get_control("Gain");
    cv::Mat picture = marker_picture(pose, kBrightLight * gain / kUnityGain).clone();
    picture(cv::Rect(0, 0, 4, 1)).setTo(automatic ? 0 : static_cast<int>(gain));
    return picture;
  });

  config::CameraConfig cam;
  cam.fps = 30;
  capture::V4l2Source source(n->capture, cam);
  const model::Calibration cal =
      calibration::load_calibration(test::source_config_dir() / "calibration/paper-device.yaml");
  tracking::MarkerTracker tracker(config::TrackingConfig{}, cal.camera, cal.distortion);
  config::ExposureConfig cfg;
  cfg.gain = kUnityGain;  // where the loop starts
  std::ostringstream log;
  exposure::ExposureLoop loop(cfg, exposure::marker_cells("DICT_4X4_50"), log);
  loop.on_open(source);
  EXPECT_EQ(control.get_control("Gain, Automatic"), 0) << "the camera's own gain loop is off";
  EXPECT_EQ(control.get_control("Gain"), 100);

  std::optional<exposure::MarkerLevels> first;
  int in_band = 0;
  for (int i = 0; i < 300 && in_band < 10; ++i) {
    const capture::Frame f = *source.next();
    const tracking::TrackResult t = tracker.track(f.gray, f.t_capture_us);
    if (!t.detected) continue;  // the test pattern until the output streams
    if (f.gray.at<uint8_t>(0, 0) != control.get_control("Gain")) continue;  // made before
    loop.update(f, t, source);
    if (!first) first = loop.last_levels();
    const exposure::MarkerLevels& m = *loop.last_levels();
    in_band = (m.clipped == 0 && m.white <= cfg.white_limit && m.white >= 170) ? in_band + 1 : 0;
  }
  std::cout << log.str();
  ASSERT_TRUE(first);
  EXPECT_GT(first->clipped, 0.5) << "the bright marker clips at unity gain";
  EXPECT_EQ(in_band, 10) << "ten frames in a row with the white below saturation";
  EXPECT_LT(loop.gain(), kUnityGain);
  EXPECT_EQ(control.get_control("Gain"), static_cast<int>(loop.gain()))
      << "the loop's gain is the device's";
  EXPECT_GE(loop.last_levels()->black, 10.0);
}

}  // namespace
}  // namespace ostd::vm
