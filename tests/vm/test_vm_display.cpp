// The drm display back-end on virtio-gpu, in the guest: the daemon finds the card by its
// driver and the connector by name, sets the connector's preferred mode after a
// test-only commit, presents with page flips, and the picture on the virtual screen (the
// host's QEMU screendump) is, where the overlay is, the picture the offscreen back-end
// draws for the same pose.
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "tests/e2e/ostd_process.hpp"
#include "tests/vm/guest_support.hpp"

namespace ostd::vm {
namespace {

namespace fs = std::filesystem;

// Asks the host for a screendump (run-guest.sh watches the out folder) and reads it.
cv::Mat screendump(const std::string& name) {
  const char* out = std::getenv("OSTD_VM_OUT");
  if (out == nullptr) return {};
  const fs::path ppm = fs::path(out) / (name + ".ppm");
  fs::remove(ppm);
  test::write_file(fs::path(out) / (name + ".screendump"), "");
  if (!wait_until([&] { return fs::exists(ppm); }, 120)) return {};
  return cv::imread(ppm.string(), cv::IMREAD_COLOR);
}

class DrmDisplay : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists("/dev/dri/card0")) GTEST_SKIP() << "no DRM card (run in the guest)";
    dir_ = test::make_temp_dir("vm-drm");
  }
  void TearDown() override {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  // The example case on a still, noiseless simulated marker: every frame the same pose.
  // The paper's calibration with the eye at the camera and no scale, so that the case
  // fills much of the picture (the paper's own draws it a few pixels large).
  fs::path config(const std::string& backend, const std::string& extra = "") {
    const fs::path cfg = test::source_config_dir();
    std::string calibration = test::read_file(cfg / "calibration/paper-device.yaml");
    const auto replace = [&](const std::string& from, const std::string& to) {
      calibration.replace(calibration.find(from), from.size(), to);
    };
    replace("scale_factor: 4.71428", "scale_factor: 1.");
    replace("-121.241", "0.");
    replace("2.0144", "0.");
    replace("-20.8211", "0.");
    fs::create_directories(dir_ / "calibration");
    test::write_file(dir_ / "calibration" / "camera-eye.yaml", calibration);
    fs::path file = dir_ / (backend + ".toml");
    test::write_file(file, "calibration = \"" +
                               (dir_ / "calibration" / "camera-eye.yaml").string() +
                               "\"\ncase = \"" + (cfg / "cases/example/case.toml").string() +
                               "\"\n[camera]\nloop = true\n[sim]\npath = \"static\"\n"
                               "noise_sigma = 0.0\n[display]\nbackend = \"" +
                               backend + "\"\n" + extra);
    return file;
  }
  fs::path dir_;
};

TEST_F(DrmDisplay, TheScreenShowsWhatTheOffscreenBackEndDrawsForTheSamePose) {
  const fs::path reference = dir_ / "offscreen.png";
  const test::ProcessResult off = test::run_ostd({"run", "--config", config("offscreen").string(),
                                                  "--frames", "20", "--png", reference.string()},
                                                 600);
  ASSERT_EQ(off.status, 0) << off.err;

  test::BackgroundOstd ostd(
      {"run", "--config",
       config("drm", "[drm]\ndriver = \"virtio_gpu\"\nconnector = \"Virtual-1\"\n").string()},
      dir_ / "stderr.txt");
  size_t at = ostd.wait_for_stderr("display drm virtio_gpu /dev/dri/card[0-9] Virtual-1 ", 180);
  ASSERT_NE(at, std::string::npos) << ostd.err();
  // Enough frames for the pose filter to have settled on the still marker.
  at = ostd.wait_for_stderr("ostd: [0-9.]+ fps", 180, at);
  at = ostd.wait_for_stderr("ostd: [0-9.]+ fps", 60, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();
  const cv::Mat screen = screendump("drm");
  EXPECT_EQ(ostd.terminate(60), 0) << ostd.err();
  std::cout << ostd.err();
  ASSERT_FALSE(screen.empty()) << "no screendump from the host";

  const cv::Mat want = cv::imread(reference.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(want.empty());
  ASSERT_GE(screen.cols, want.cols);
  ASSERT_GE(screen.rows, want.rows);
  const cv::Mat got = screen(cv::Rect(0, 0, want.cols, want.rows));
  int overlay = 0, differ = 0;
  for (int y = 0; y < want.rows; ++y) {
    for (int x = 0; x < want.cols; ++x) {
      const cv::Vec3b& a = want.at<cv::Vec3b>(y, x);
      const cv::Vec3b& b = got.at<cv::Vec3b>(y, x);
      if (a == cv::Vec3b(0, 0, 0) && b == cv::Vec3b(0, 0, 0)) continue;
      ++overlay;
      if (cv::norm(cv::Vec3i(a) - cv::Vec3i(b), cv::NORM_INF) > 2) ++differ;
    }
  }
  std::cout << "drm screendump: " << differ << " of " << overlay
            << " overlay pixels differ from the offscreen picture by more than 2 levels\n";
  EXPECT_GT(overlay, 2000) << "the case is on screen";
  EXPECT_LE(differ, overlay / 200) << differ << " of " << overlay << " overlay pixels differ";
  // The rest of the screen (the mode is larger than the microdisplay's picture) is black.
  cv::Mat rest = screen.clone();
  rest(cv::Rect(0, 0, want.cols, want.rows)).setTo(cv::Scalar(0, 0, 0));
  EXPECT_EQ(cv::countNonZero(rest.reshape(1)), 0);
}

// The connector's sysfs "status" forces it off and lets it be detected again, as a cable
// pulled and pushed back: the kernel then reports it disconnected, sends a hot-plug event,
// and reports it connected again. The daemon goes on through it, says so in the journal,
// and sets the mode again when it is back: the screen shows the case again.
TEST_F(DrmDisplay, AConnectorUnpluggedAndBackIsSurvivedAndShowsThePictureAgain) {
  fs::path status;
  for (const auto& e : fs::directory_iterator("/sys/class/drm")) {
    if (e.path().filename().string().ends_with("-Virtual-1")) status = e.path() / "status";
  }
  ASSERT_FALSE(status.empty()) << "no Virtual-1 connector in /sys/class/drm";
  test::BackgroundOstd ostd(
      {"run", "--config",
       config("drm", "[drm]\ndriver = \"virtio_gpu\"\nconnector = \"Virtual-1\"\n").string()},
      dir_ / "stderr.txt");
  size_t at = ostd.wait_for_stderr("ostd: [0-9.]+ fps", 240);
  ASSERT_NE(at, std::string::npos) << ostd.err();

  test::write_file(status, "off");
  at = ostd.wait_for_stderr(
      "ostd: display: connector Virtual-1 on /dev/dri/card[0-9] is disconnected; the picture "
      "is shown again when it is back",
      60, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();
  // Still running: the frame loop goes on with the connector gone.
  at = ostd.wait_for_stderr("ostd: [0-9.]+ fps", 60, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();

  test::write_file(status, "detect");
  at = ostd.wait_for_stderr(
      "ostd: display: the picture is shown again: drm virtio_gpu .* connector back 1 times", 60,
      at);
  ASSERT_NE(at, std::string::npos) << ostd.err();
  at = ostd.wait_for_stderr("ostd: [0-9.]+ fps", 60, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();
  const cv::Mat screen = screendump("drm-back");
  EXPECT_EQ(ostd.terminate(60), 0) << ostd.err();
  ASSERT_FALSE(screen.empty()) << "no screendump from the host";
  cv::Mat gray;
  cv::cvtColor(screen, gray, cv::COLOR_BGR2GRAY);
  EXPECT_GT(cv::countNonZero(gray), 2000) << "the case is on screen again";
}

TEST_F(DrmDisplay, AConnectorThatIsNotThereIsNamedWithTheOnesThatAre) {
  const test::ProcessResult r =
      test::run_ostd({"run", "--config", config("drm", "[drm]\nconnector = \"DSI-1\"\n").string(),
                      "--frames", "1"},
                     300);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("drm display: no KMS card with connector DSI-1; cards: /dev/dri/card"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("Virtual-1 (connected)"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace ostd::vm
