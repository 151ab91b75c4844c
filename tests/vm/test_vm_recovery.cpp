// A camera that goes away, stops delivering or fails, on vivid in the guest: what
// V4l2Source says each time, and that the ostd daemon shows the "no camera" state, says
// what happened in its journal, takes the camera back when it returns, and gives up with
// exit status 1 after its bounded attempts.
#include <linux/videodev2.h>
#include <sys/ioctl.h>

#include <chrono>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "daemon/capture/v4l2_source.hpp"
#include "overlay/renderer.hpp"
#include "tests/e2e/ostd_process.hpp"
#include "tests/vm/guest_support.hpp"

namespace ostd::vm {
namespace {

namespace fs = std::filesystem;
using capture::CameraError;
using capture::CameraFault;
using capture::V4l2Options;
using capture::V4l2Source;

config::CameraConfig camera() {
  config::CameraConfig cam;
  cam.fps = 30;
  return cam;
}

// The fault next() ends in, trying for at most `frames` frames.
std::optional<CameraFault> fault_within(V4l2Source& source, int frames, std::string* what) {
  for (int i = 0; i < frames; ++i) {
    try {
      source.next();
    } catch (const CameraError& e) {
      *what = e.what();
      return e.fault();
    }
  }
  return std::nullopt;
}

class VividLoss : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto n = vivid_or_none(0);
    if (!n) GTEST_SKIP() << "no vivid instance 0 (run in the guest: make vm-test)";
    nodes_ = *n;
    // The webcam input: its test pattern streams without anything on the output.
    const V4l2Node cap(nodes_.capture);
    uint32_t webcam = 0;
    ASSERT_EQ(ioctl(cap.fd(), VIDIOC_S_INPUT, &webcam), 0);
  }
  VividNodes nodes_;
};

TEST_F(VividLoss, ADisconnectedDeviceIsGone) {
  std::string what;
  {
    V4l2Source source(nodes_.capture, camera());
    ASSERT_TRUE(source.next());
    {
      const V4l2Node out(nodes_.output);
      out.press("Disconnect");
    }
    EXPECT_EQ(fault_within(source, 5, &what), CameraFault::kDeviceGone) << what;
    EXPECT_NE(what.find("v4l2:" + nodes_.capture + ": device gone"), std::string::npos) << what;
  }
  // vivid comes back once every file on it is closed, as a replugged camera would.
  ASSERT_TRUE(wait_until(
      [&] {
        try {
          V4l2Source again(nodes_.capture, camera());
          return again.next().has_value();
        } catch (const CameraError&) {
          return false;
        }
      },
      30));
}

TEST_F(VividLoss, ACameraThatDropsEveryFrameGivesNoFrames) {
  V4l2Options quick;
  quick.timeout_ms = 500;
  V4l2Source source(nodes_.capture, camera(), quick);
  ASSERT_TRUE(source.next());
  const V4l2Node cap(nodes_.capture);
  cap.set_control("Percentage of Dropped Buffers", 100);
  std::string what;
  EXPECT_EQ(fault_within(source, 100, &what), CameraFault::kNoFrames) << what;
  EXPECT_NE(what.find("no frame from " + nodes_.capture + " in 500 ms"), std::string::npos) << what;
  cap.set_control("Percentage of Dropped Buffers", 0);
}

TEST_F(VividLoss, AFatalStreamingErrorIsAFailure) {
  V4l2Source source(nodes_.capture, camera());
  ASSERT_TRUE(source.next());
  const V4l2Node cap(nodes_.capture);
  cap.press("Inject Fatal Streaming Error");
  std::string what;
  EXPECT_EQ(fault_within(source, 10, &what), CameraFault::kFailed) << what;
  EXPECT_NE(what.find("streaming error"), std::string::npos) << what;
}

// The daemon itself, in the background, on the webcam input.
class DaemonLoss : public VividLoss {
 protected:
  void SetUp() override {
    VividLoss::SetUp();
    if (IsSkipped()) return;
    dir_ = test::make_temp_dir(::testing::UnitTest::GetInstance()->current_test_info()->name());
    png_ = dir_ / "display.png";
  }
  void TearDown() override {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  fs::path config(const std::string& camera_extra, const std::string& recovery) {
    return write_v4l2_config(dir_, nodes_.capture, camera_extra,
                             "[recovery]\n" + recovery + "\n[display]\npng = \"" + png_.string() +
                                 "\"\npng_every = 1\n");
  }
  // The picture shows the "no camera" state: the red indicator, white text beside it,
  // and nothing else lit.
  void expect_no_camera_picture() {
    ASSERT_TRUE(wait_until([&] { return fs::exists(png_); }, 30));
    const cv::Mat bgr = cv::imread(png_.string(), cv::IMREAD_COLOR);
    ASSERT_FALSE(bgr.empty());
    const overlay::IndicatorRect ind = overlay::indicator_rect(bgr.rows);
    const cv::Vec3b red = bgr.at<cv::Vec3b>(ind.row + ind.size / 2, ind.column + ind.size / 2);
    EXPECT_EQ(red, cv::Vec3b(0, 0, 255)) << "the red indicator";
    int text = 0, other = 0;
    const overlay::IndicatorRect origin = overlay::message_origin(bgr.rows);
    for (int y = 0; y < bgr.rows; ++y) {
      for (int x = 0; x < bgr.cols; ++x) {
        const cv::Vec3b& p = bgr.at<cv::Vec3b>(y, x);
        if (p == cv::Vec3b(0, 0, 0)) continue;
        const bool grey = p[0] == p[1] && p[1] == p[2];
        const bool in_indicator =
            x >= ind.column && x < ind.column + ind.size && y >= ind.row && y < ind.row + ind.size;
        if (grey && x >= origin.column && y >= origin.row) {
          ++text;
        } else if (!in_indicator) {
          ++other;
        }
      }
    }
    EXPECT_GT(text, 100) << "the message beside the indicator";
    EXPECT_EQ(other, 0) << "nothing of the case is drawn";
  }
  fs::path dir_, png_;
};

TEST_F(DaemonLoss, SurvivesDisconnectNoFramesAndUnbindingAndTakesTheCameraBack) {
  const fs::path cfg = config("", "attempts = 40\ninterval_s = [0.2, 1.0]\ntimeout_ms = 1500");
  test::BackgroundOstd ostd({"run", "--config", cfg.string()}, dir_ / "stderr.txt");
  size_t at = ostd.wait_for_stderr("ostd: [0-9.]+ fps", 180);
  ASSERT_NE(at, std::string::npos) << ostd.err();

  // 1. Unplugged: vivid's Disconnect, with our file kept open so it stays gone a while.
  {
    const V4l2Node out(nodes_.output);
    out.press("Disconnect");
    at = ostd.wait_for_stderr("ostd: camera lost: device gone: v4l2:" + nodes_.capture, 60, at);
    ASSERT_NE(at, std::string::npos) << ostd.err();
    at = ostd.wait_for_stderr("ostd: camera down: device gone", 60, at);
    ASSERT_NE(at, std::string::npos) << ostd.err();
    fs::remove(png_);
    expect_no_camera_picture();
  }
  at = ostd.wait_for_stderr("ostd: camera back: v4l2:" + nodes_.capture, 60, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();

  // 2. No frames: the driver drops every buffer; then delivers again.
  {
    const V4l2Node cap(nodes_.capture);
    cap.set_control("Percentage of Dropped Buffers", 100);
    at = ostd.wait_for_stderr("ostd: camera lost: no frames: .*no frame from", 60, at);
    ASSERT_NE(at, std::string::npos) << ostd.err();
    cap.set_control("Percentage of Dropped Buffers", 0);
  }
  at = ostd.wait_for_stderr("ostd: camera back", 60, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();

  // 3. The driver unbound from the device and bound again, as a USB camera replugged.
  ASSERT_TRUE(shell("echo vivid.0 > /sys/bus/platform/drivers/vivid/unbind"));
  at = ostd.wait_for_stderr("ostd: camera lost: device gone", 60, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();
  ASSERT_TRUE(shell("echo vivid.0 > /sys/bus/platform/drivers/vivid/bind"));
  at = ostd.wait_for_stderr("ostd: camera back", 60, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();
  at = ostd.wait_for_stderr("ostd: [0-9.]+ fps", 60, at);
  ASSERT_NE(at, std::string::npos) << "frames flow again: " << ostd.err();

  EXPECT_EQ(ostd.terminate(60), 0) << ostd.err();
  // The daemon's journal of the whole run, into the guest's log for whoever reads it.
  std::cout << "---- ostd run's stderr:\n" << ostd.err() << "----" << std::endl;
}

TEST_F(DaemonLoss, AFormatTheCameraLacksIsShownThenTheDaemonGivesUpWithStatus1) {
  const fs::path cfg =
      config("pixel_format = \"MJPEG\"\n", "attempts = 3\ninterval_s = [0.3, 0.3]");
  test::BackgroundOstd ostd({"run", "--config", cfg.string()}, dir_ / "stderr.txt");
  size_t at =
      ostd.wait_for_stderr("ostd: camera down: wrong format: v4l2:" + nodes_.capture +
                               ": \"vivid\" does not offer pixel_format MJPEG; it offers YUYV",
                           180);
  ASSERT_NE(at, std::string::npos) << ostd.err();
  expect_no_camera_picture();
  at = ostd.wait_for_stderr("gave up after 3 attempts", 60, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();
  // It exits on its own right after the line; a SIGTERM before then would end it with 0.
  std::this_thread::sleep_for(std::chrono::seconds(3));
  EXPECT_EQ(ostd.terminate(60), 1) << "exit status 1, for systemd to restart it: " << ostd.err();
}

}  // namespace
}  // namespace ostd::vm
