// The libcamera: source on vimc, the kernel's virtual media-controller camera (built out
// of tree by prepare-kernel.sh), through Debian's libcamera and its vimc pipeline handler:
// the cameras listed when the one asked for is not there, a format or size the camera
// lacks refused with what it offers, streaming with recycled requests, SensorTimestamp on
// CLOCK_MONOTONIC, draining to the newest frame, controls that travel with the next
// request, and a camera whose driver goes away shown as gone, the process ending for
// systemd to restart it, and a new process streaming once the driver is back.
//
// libcamera lists only the devices udev has initialised, so the suite runs udevd in the
// guest (as the box runs it) for its own duration.
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <libcamera/control_ids.h>
#include <libcamera/controls.h>
#include <opencv2/core.hpp>

#include "daemon/capture/camera_controls.hpp"
#include "daemon/capture/libcamera_source.hpp"
#include "daemon/capture/reconnecting_source.hpp"
#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"
#include "tests/vm/guest_support.hpp"

namespace ostd::vm {
namespace {

namespace lc = libcamera;
using capture::CameraError;
using capture::CameraFault;
using capture::LibcameraSource;

// The camera of libcamera's vimc pipeline: the sensor it streams from.
constexpr const char* kVimcId = "platform/vimc.0 Sensor B";
constexpr const char* kUdev = "SYSTEMD_IGNORE_CHROOT=1 ";  // the guest runs in a chroot

config::CameraConfig camera(int width = 160, int height = 120) {
  config::CameraConfig cam;
  cam.width = width;
  cam.height = height;
  cam.fps = 30;
  cam.pixel_format = "BGR888";  // vimc's pipeline gives BGR888 and RGB888 only
  return cam;
}

// Frames take a while through vimc's pipeline under TCG (a few a second at 160x120,
// slower at first and on a loaded host): a generous bound, never a speed the test relies on.
capture::LibcameraOptions options() {
  capture::LibcameraOptions o;
  o.timeout_ms = 20000;
  return o;
}

std::string open_error(const std::string& which, const config::CameraConfig& cam,
                       CameraFault* fault) {
  try {
    LibcameraSource source(which, cam);
    return "opened " + source.describe();
  } catch (const CameraError& e) {
    *fault = e.fault();
    return e.what();
  }
}

double mean_of(const capture::Frame& f) {
  return cv::mean(f.gray)[0];
}

class LibcameraVimc : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!std::filesystem::exists("/sys/bus/platform/devices/vimc.0")) return;
    const std::string udev = kUdev;
    // Started here unless it runs already (the process started by the last test).
    udev_ = shell(udev + "udevadm control --ping --timeout=5 2>/dev/null");
    if (!udev_) {
      started_udev_ = shell(udev + "/lib/systemd/systemd-udevd --daemon --resolve-names=never");
      udev_ = started_udev_;
    }
    udev_ = udev_ &&
            shell(udev +
                  "udevadm trigger --action=add --subsystem-match=media "
                  "--subsystem-match=video4linux") &&
            shell(udev + "udevadm settle --timeout=60");
  }
  static void TearDownTestSuite() {
    if (started_udev_) shell(std::string(kUdev) + "udevadm control --exit");
    started_udev_ = false;
  }
  void SetUp() override {
    if (!std::filesystem::exists("/sys/bus/platform/devices/vimc.0")) {
      GTEST_SKIP() << "no vimc (run in the guest: make vm-test)";
    }
    ASSERT_TRUE(udev_) << "udevd did not start in the guest";
  }
  static bool udev_;
  static bool started_udev_;
};
bool LibcameraVimc::udev_ = false;
bool LibcameraVimc::started_udev_ = false;

TEST_F(LibcameraVimc, ACameraThatIsNotThereIsNamedWithTheOnesThatAre) {
  CameraFault fault{};
  const std::string by_index = open_error("3", camera(), &fault);
  EXPECT_EQ(fault, CameraFault::kDeviceGone);
  EXPECT_EQ(by_index,
            std::string("libcamera: no camera 3; libcamera lists 1: 0 \"") + kVimcId + "\"");
  const std::string by_id = open_error("/base/soc/i2c0mux/i2c@1/imx708@1a", camera(), &fault);
  EXPECT_NE(by_id.find("no camera \"/base/soc/i2c0mux/i2c@1/imx708@1a\"; libcamera lists 1: 0 \"" +
                       std::string(kVimcId) + "\""),
            std::string::npos)
      << by_id;
}

TEST_F(LibcameraVimc, AFormatOrSizeTheCameraLacksIsRefusedWithWhatItOffers) {
  CameraFault fault{};
  config::CameraConfig yuyv = camera();
  yuyv.pixel_format = "YUYV";
  const std::string format = open_error(kVimcId, yuyv, &fault);
  EXPECT_EQ(fault, CameraFault::kWrongFormat);
  EXPECT_NE(format.find(std::string("libcamera:") + kVimcId +
                        ": does not offer pixel_format YUYV; it offers BGR888, RGB888"),
            std::string::npos)
      << format;

  fault = {};
  const std::string size = open_error(kVimcId, camera(4200, 2400), &fault);
  EXPECT_EQ(fault, CameraFault::kWrongFormat);
  EXPECT_NE(size.find("does not offer 4200x2400 BGR888 (libcamera adjusted it to "),
            std::string::npos)
      << size;
  EXPECT_NE(size.find("it offers 160x120, "), std::string::npos) << size;
  EXPECT_NE(size.find("set camera.width and camera.height to a size it offers"), std::string::npos)
      << size;
}

TEST_F(LibcameraVimc, StreamsWithRecycledRequestsAndSensorTimestampsOnTheMonotonicClock) {
  const int64_t opened_us = monotonic_us();
  LibcameraSource source("0", camera(), options());
  EXPECT_EQ(source.camera_id(), kVimcId);
  EXPECT_NE(source.describe().find(std::string("libcamera:") + kVimcId + " 160x120 BGR888"),
            std::string::npos)
      << source.describe();

  // More frames than there are buffers: only recycled requests can bring them.
  constexpr int kFrames = 6;
  int64_t last = 0;
  for (int i = 0; i < kFrames; ++i) {
    const std::optional<capture::Frame> f = source.next();
    const int64_t now = monotonic_us();
    ASSERT_TRUE(f);
    ASSERT_FALSE(f->down);
    EXPECT_EQ(f->gray.cols, 160);
    EXPECT_EQ(f->gray.rows, 120);
    cv::Scalar mean, stddev;
    cv::meanStdDev(f->gray, mean, stddev);
    EXPECT_GT(stddev[0], 10.0) << "vimc's test pattern, not a flat buffer";
    EXPECT_GT(f->t_capture_us, last) << "frame " << i;
    EXPECT_LE(f->t_capture_us, now) << "a frame is not finished after it was handed out";
    EXPECT_GT(f->t_capture_us, opened_us) << "on CLOCK_MONOTONIC, made after the camera opened";
    last = f->t_capture_us;
  }
  EXPECT_TRUE(source.sensor_timestamps()) << source.describe();
  const std::vector<std::string> md = source.last_metadata();
  EXPECT_TRUE(std::any_of(md.begin(), md.end(),
                          [](const std::string& s) { return s.starts_with("SensorTimestamp="); }));
}

TEST_F(LibcameraVimc, DrainsToTheNewestFrameAndCountsTheRestAsDropped) {
  LibcameraSource source(kVimcId, camera(), options());
  const std::optional<capture::Frame> first = source.next();
  ASSERT_TRUE(first);
  const uint64_t dropped_before = source.dropped();
  // Until libcamera has completed two requests that nobody took.
  ASSERT_TRUE(wait_until([&] { return source.waiting() >= 2; }, 60));
  const std::optional<capture::Frame> f = source.next();
  ASSERT_TRUE(f);
  EXPECT_GE(source.dropped(), dropped_before + 1) << "the older ones went back to the camera";
  EXPECT_EQ(source.waiting(), 0u);
  EXPECT_GT(f->t_capture_us, first->t_capture_us);
}

TEST_F(LibcameraVimc, ControlsTravelWithTheNextRequestAndTheCameraSaysWhatItLacks) {
  LibcameraSource source(kVimcId, camera(), options());
  // vimc's pipeline lists Brightness, Contrast and Saturation, and no exposure or gain.
  capture::CameraControls* controls = source.controls();
  ASSERT_NE(controls, nullptr);
  EXPECT_FALSE(controls->exposure_us());
  EXPECT_FALSE(controls->gain());
  EXPECT_EQ(controls->describe(),
            "no exposure or gain control (libcamera lists no ExposureTime or AnalogueGain)");
  try {
    controls->set_exposure_us(5000);
    ADD_FAILURE() << "set an exposure vimc does not have";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()),
              std::string("libcamera:") + kVimcId + ": the camera has no ExposureTime control");
  }

  // The path ExposureTime and AnalogueGain take on a sensor that has them: a control
  // queued here goes with the next request back to the camera, and changes the picture.
  auto settle_to = [&](float brightness, const std::function<bool(double)>& reached) {
    lc::ControlList list(lc::controls::controls);
    list.set(lc::controls::Brightness, brightness);
    source.queue_controls(list);
    for (int i = 0; i < 20; ++i) {
      const std::optional<capture::Frame> f = source.next();
      if (f && reached(mean_of(*f))) return true;
    }
    return false;
  };
  std::optional<capture::Frame> f = source.next();
  ASSERT_TRUE(f);
  const double neutral = mean_of(*f);
  EXPECT_TRUE(settle_to(1.0f, [&](double m) { return m > neutral + 30; })) << "from " << neutral;
  // The sensor keeps its control values for the next one to open it.
  EXPECT_TRUE(settle_to(0.0f, [&](double m) { return std::abs(m - neutral) < 5; }));
}

// Runs this test binary's test `name` in a process of its own (as the daemon that
// systemd restarts), its output in `output`; the process's exit status.
int run_child(const std::string& name, const std::string& role, std::string* output) {
  const std::string self = std::filesystem::read_symlink("/proc/self/exe").string();
  // In the run's folder (guest-tests.sh's OSTD_VM_OUT), so that the host keeps it.
  const char* out = std::getenv("OSTD_VM_OUT");
  const std::string log = std::string(out != nullptr && *out != '\0' ? out : "/tmp") +
                          "/libcamera-child-" + role + ".log";
  const int status =
      std::system(("OSTD_VM_LIBCAMERA_CHILD=" + role + " " + self +
                   " --gtest_color=no --gtest_filter=LibcameraVimc." + name + " >" + log + " 2>&1")
                      .c_str());
  std::ifstream in(log);
  *output = std::string(std::istreambuf_iterator<char>(in), {});
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

bool child(const char* role) {
  const char* r = std::getenv("OSTD_VM_LIBCAMERA_CHILD");
  return r != nullptr && std::string(r) == role;
}

// A CSI-like camera (no hot-unplug in its pipeline) whose driver goes away while it
// streams: the daemon's source shows it as gone, then, since libcamera 0.3 can neither
// stop nor release such a camera in a running process, the process exits for systemd to
// restart it, and the restarted process streams once the driver is back.
TEST_F(LibcameraVimc, ALostCameraIsShownAsGoneAndTheRestartedDaemonTakesItBack) {
  if (std::getenv("OSTD_VM_LIBCAMERA_CHILD") != nullptr) GTEST_SKIP() << "the parent's";
  std::string lost;
  const int status = run_child("TheDaemonLosesTheCamera", "lose", &lost);
  EXPECT_EQ(status, 1) << lost;
  EXPECT_NE(lost.find("lost and shown as gone"), std::string::npos) << lost;
  EXPECT_NE(lost.find("ostd: libcamera: a camera whose device went away while streaming cannot "
                      "be released in a running process (libcamera 0.3 aborts on it); exiting "
                      "for systemd to restart ostd"),
            std::string::npos)
      << lost;
  EXPECT_EQ(lost.find("FATAL"), std::string::npos) << "libcamera aborted: " << lost;

  // The module unloaded and loaded again (no process holds the camera now), and the
  // restarted daemon streams.
  ASSERT_TRUE(shell("rmmod vimc"));
  const char* kroot = std::getenv("OSTD_VM_KERNEL_ROOT");
  ASSERT_NE(kroot, nullptr) << "guest-tests.sh exports the prepared kernel's root";
  ASSERT_TRUE(shell("modprobe -d " + std::string(kroot) + " vimc"));
  ASSERT_TRUE(shell(std::string(kUdev) + "udevadm settle --timeout=60"));
  std::string fresh;
  EXPECT_EQ(run_child("AFreshProcessStreamsFromTheCameraAgain", "fresh", &fresh), 0) << fresh;
}

// In the child "lose" only: the daemon's source, vimc unbound under it.
TEST_F(LibcameraVimc, TheDaemonLosesTheCamera) {
  if (!child("lose"))
    GTEST_SKIP() << "run by ALostCameraIsShownAsGoneAndTheRestartedDaemonTakesItBack";
  capture::ReconnectOptions reconnect;
  reconnect.attempts = 3;
  reconnect.first_interval_s = 0.2;
  reconnect.max_interval_s = 0.5;
  reconnect.down_frame_s = 0.05;
  reconnect.frame_timeout_ms = 20000;
  std::ostringstream log;
  std::unique_ptr<capture::FrameSource> source = capture::open_recovering_source(
      std::string("libcamera:") + kVimcId, camera(), config::SimConfig{}, config::TrackingConfig{},
      {}, reconnect, log);
  auto* reconnecting = dynamic_cast<capture::ReconnectingSource*>(source.get());
  ASSERT_NE(reconnecting, nullptr) << "libcamera: is a device: the daemon reopens it";
  // A frame whose picture is there, or whose `down` says why not, within `frames` calls.
  auto next_until = [&](bool want_picture, int frames) -> std::optional<capture::Frame> {
    for (int i = 0; i < frames; ++i) {
      std::optional<capture::Frame> f = source->next();
      if (f && (want_picture ? !f->down : f->down.has_value())) return f;
    }
    return std::nullopt;
  };
  ASSERT_TRUE(next_until(true, 200)) << log.str();

  // libcamera reports removal only for hot-pluggable (UVC) cameras; the source sees the
  // device nodes it holds removed.
  ASSERT_TRUE(shell("echo vimc.0 > /sys/bus/platform/drivers/vimc/unbind"));
  const std::optional<capture::Frame> down = next_until(false, 400);
  ASSERT_TRUE(down) << log.str();
  EXPECT_EQ(down->down->fault, CameraFault::kDeviceGone) << down->down->message;
  ASSERT_NE(down->down->message.find(std::string("libcamera:") + kVimcId +
                                     ": camera gone: its device nodes were removed"),
            std::string::npos)
      << down->down->message;
  EXPECT_FALSE(reconnecting->up());
  ASSERT_NE(log.str().find("ostd: camera lost: device gone: libcamera:" + std::string(kVimcId) +
                           ": camera gone"),
            std::string::npos)
      << log.str();
  std::cout << "lost and shown as gone: " << down->down->message << std::endl;
  // The next attempt to open it ends the process (exit status 1).
  for (int i = 0; i < 1000; ++i) source->next();
  ADD_FAILURE() << "the process went on";
}

// In the child "fresh" only: the daemon as systemd restarts it.
TEST_F(LibcameraVimc, AFreshProcessStreamsFromTheCameraAgain) {
  if (!child("fresh"))
    GTEST_SKIP() << "run by ALostCameraIsShownAsGoneAndTheRestartedDaemonTakesItBack";
  LibcameraSource source(kVimcId, camera(), options());
  for (int i = 0; i < 3; ++i) {
    const std::optional<capture::Frame> f = source.next();
    ASSERT_TRUE(f);
    EXPECT_EQ(f->gray.cols, 160);
  }
}

}  // namespace
}  // namespace ostd::vm
