// The guided recalibration end to end on the host: the daemon's frame loop with the real
// tracker, renderer (offscreen), calibration store and reloader, the simulated camera
// rendering the marker where a scripted wearer holds the head, and the wearer pressing
// the recalibrate button. The wearer's eye is the truth of wearer_model.hpp; each of its
// alignments misses the crosshair by a known, seeded Gaussian error.
#include <atomic>
#include <filesystem>
#include <functional>
#include <iostream>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/calibration/calibration_file.hpp"
#include "daemon/calibration/calibration_store.hpp"
#include "daemon/calibration/spaam_points.hpp"
#include "daemon/capture/sim_scene.hpp"
#include "daemon/common/clock.hpp"
#include "daemon/recalibration/guided_spaam.hpp"
#include "daemon/runtime/calibration_watcher.hpp"
#include "daemon/runtime/frame_loop.hpp"
#include "daemon/tracking/marker_tracker.hpp"
#include "overlay/display.hpp"
#include "overlay/renderer.hpp"
#include "tests/e2e/ostd_process.hpp"
#include "tests/recalibration/wearer_model.hpp"

namespace ostd::test {
namespace {

namespace fs = std::filesystem;
using controls::PressKind;
using recalibration::GuidedSpaam;
using recalibration::Phase;

// What the wearer does, and how well.
struct Script {
  double noise_px = 1.0;  // σ of each alignment's error, per axis, display pixels
  unsigned seed = 1;
  // At this target (0-based) the first press comes while the head is turned away, the
  // marker out of the camera's view; -1: never.
  int look_away_at = -1;
  // At this target a long press instead of the confirmation; -1: never.
  int cancel_at = -1;
};

// Holds the head still for kHoldFrames at each target before pressing, as a person
// settles before confirming; reads the target from the guidance the last picture showed.
class ScriptedWearer {
 public:
  static constexpr int kHoldFrames = 3;

  ScriptedWearer(const Script& script, GuidedSpaam& guide)
      : script_(script), guide_(guide), rng_(script.seed), noise_(0.0, script.noise_px) {}

  // Before the frame is taken: where the head is. std::nullopt once the run is over
  // and a few frames have shown its end.
  std::optional<Eigen::Matrix4d> head_for_next_frame() {
    press_.reset();
    ++frame_;
    const recalibration::Progress p = guide_.progress();
    if (!started_) {
      // The long press that starts it, with the head anywhere.
      if (frame_ == 2) {
        press_ = PressKind::kLong;
        started_ = true;
      }
      return rest_;
    }
    if (p.phase == Phase::kIdle) {
      if (++frames_after_ > 5) return std::nullopt;
      return rest_;
    }
    const int target = p.target - 1;
    if (target != aligning_ || p.refused != refused_seen_) {
      // A new target, or the last press was refused: align (again).
      const bool new_target = target != aligning_;
      aligning_ = target;
      refused_seen_ = p.refused;
      held_ = 0;
      if (new_target) {
        const recalibration::Guidance shown = guide_.guidance();
        const Eigen::Vector2d seen =
            shown.crosshair_px->cast<double>() + Eigen::Vector2d(noise_(rng_), noise_(rng_));
        pose_ = wearer.head_pose(seen, target % 2 == 0 ? kNearMm : kFarMm);
        looking_away_ = target == script_.look_away_at;
      } else {
        looking_away_ = false;
      }
    }
    if (++held_ == kHoldFrames) {
      press_ = target == script_.cancel_at ? PressKind::kLong : PressKind::kShort;
    }
    if (looking_away_) {
      // Turned far to the side: the marker is out of the picture.
      Eigen::Matrix4d away = pose_;
      away(0, 3) += 400.0;
      return away;
    }
    return pose_;
  }
  // During the frame: the press made now, if any.
  std::optional<PressKind> press() const { return press_; }

  Wearer wearer;

 private:
  Script script_;
  GuidedSpaam& guide_;
  std::mt19937 rng_;
  std::normal_distribution<double> noise_;
  Eigen::Matrix4d rest_ = wearer.head_pose(Eigen::Vector2d(215, 120), 400);
  Eigen::Matrix4d pose_ = rest_;
  std::optional<PressKind> press_;
  bool started_ = false, looking_away_ = false;
  int frame_ = 0, aligning_ = -1, refused_seen_ = 0, held_ = 0, frames_after_ = 0;
};

// The simulated camera (SimScene, the renderer behind sim:) showing the marker where the
// wearer's head puts it, with the sim's default blur and noise.
class HeadCamera final : public capture::FrameSource {
 public:
  explicit HeadCamera(ScriptedWearer& wearer)
      : wearer_(wearer), scene_(640, 480, config::SimConfig{}, config::TrackingConfig{}) {}

  std::optional<capture::Frame> next() override {
    const std::optional<Eigen::Matrix4d> head = wearer_.head_for_next_frame();
    if (!head) return std::nullopt;
    scene_.render(*head, radiance_);
    cv::GaussianBlur(radiance_, radiance_, cv::Size(), 0.6);
    cv::Mat noise(radiance_.size(), CV_32FC1);
    rng_.fill(noise, cv::RNG::NORMAL, 0.0, 2.0);
    capture::Frame f;
    const cv::Mat exposed = radiance_ + noise;
    exposed.convertTo(f.gray, CV_8UC1);  // saturating
    f.t_capture_us = monotonic_us();
    f.sequence = sequence_++;
    f.T_cam_marker_truth = *head;
    return f;
  }
  std::string describe() const override { return "the scripted wearer's head camera"; }

 private:
  ScriptedWearer& wearer_;
  capture::SimScene scene_;
  cv::Mat radiance_;
  cv::RNG rng_{12345};
  uint64_t sequence_ = 0;
};

class RecalibrationE2e : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = make_temp_dir("recalibration-e2e");
    fs::create_directories(dir / "calibration");
    file = dir / "calibration" / "current.yaml";
    fs::copy_file(source_config_dir() / "calibration" / "paper-device.yaml", file);
    before = read_file(file);
  }
  void TearDown() override { fs::remove_all(dir); }

  // Runs the frame loop until the wearer is done; returns the log.
  std::string run(const Script& script) {
    std::ostringstream log;
    const model::Calibration calibration = calibration::load_calibration(file);
    const config::TrackingConfig tracking;
    tracking::MarkerTracker tracker(tracking, calibration.camera, calibration.distortion,
                                    tracking::tracker_options(tracking));
    runtime::CalibrationReloader reloader(file, tracking, log);
    recalibration::StoreSink store(file);
    GuidedSpaam guide({}, calibration.display_width, calibration.display_height, store, log);
    ScriptedWearer wearer(script, guide);
    HeadCamera camera(wearer);
    std::unique_ptr<overlay::Display> display =
        overlay::open_offscreen_display(calibration.display_width, calibration.display_height);
    overlay::Renderer renderer(*display, {});

    runtime::LoopOptions options;
    options.status = &log;
    options.calibration_reloader = &reloader;
    options.recalibration_guide = &guide;
    options.poll_devices = [&] {
      if (const std::optional<PressKind> press = wearer.press()) guide.button(*press);
      return 1.0;
    };
    options.after_frame = [&](const runtime::LoopSummary&) {
      // The picture shows what the guidance says: the first target's crosshair.
      const recalibration::Progress p = guide.progress();
      if (p.phase == Phase::kAligning && p.target == 1 && !crosshair_seen) {
        const cv::Mat rgba = display->read_pixels();
        const cv::Vec4b& centre = rgba.at<cv::Vec4b>(60, 54);
        const cv::Vec4b& beside = rgba.at<cv::Vec4b>(60, 54 + overlay::kCrosshairArmPx + 2);
        crosshair_seen = centre[1] == 255 && centre[0] == 0 && beside[1] == 0;
      }
    };
    const std::atomic<bool> stop{false};
    summary =
        runtime::run_frame_loop(camera, tracker, calibration, *display, renderer, options, stop);
    last = guide.progress().last;
    alignments_used = static_cast<int>(guide.alignments().size());
    truth = wearer.wearer.P_display_cam();
    return log.str();
  }

  fs::path dir, file;
  std::string before, last;
  runtime::LoopSummary summary;
  bool crosshair_seen = false;
  int alignments_used = 0;
  Eigen::Matrix<double, 3, 4> truth;
};

// The figures the README's tests table quotes come from these runs.
TEST_F(RecalibrationE2e, NoisyAlignmentsRecoverTheEyeAndTheResultIsStoredAndTakenLive) {
  Script script;
  script.noise_px = 1.0;
  script.look_away_at = 2;
  const std::string log = run(script);
  EXPECT_TRUE(crosshair_seen) << "the first target's crosshair on the display";
  EXPECT_NE(log.find("ostd: recalibration confirmation of target 3 of 8 by the button (short "
                     "press) refused: the marker is not in view"),
            std::string::npos)
      << log;
  ASSERT_EQ(last.rfind("accepted: RMS ", 0), 0u) << log;

  const calibration::StoreListing listing = calibration::CalibrationStore(file).list();
  ASSERT_TRUE(listing.current) << listing.current_problem;
  EXPECT_EQ(listing.current->method, "spaam-guided");
  ASSERT_TRUE(listing.current->rms_px);
  EXPECT_LT(*listing.current->rms_px, 2.5);
  ASSERT_EQ(listing.history.size(), 2u) << "the new one, and the one it replaced";
  EXPECT_EQ(listing.history[1].record.method, "paper-table-1");
  ASSERT_TRUE(listing.current->calibration.P_display_cam);
  const double error =
      max_reprojection_difference_px(*listing.current->calibration.P_display_cam, truth);
  std::cout << "recovered projection: RMS " << *listing.current->rms_px
            << " px, largest error over the working volume " << error << " px" << std::endl;
  EXPECT_LT(error, 3.0) << "within 3 px of the truth over the working volume";

  // Taken into use by the running loop, through the reloader, within the frames after.
  EXPECT_NE(log.find("ostd: calibration reloaded from " + file.string() + " (method spaam-guided"),
            std::string::npos)
      << log;
  // The alignments are there for `ostd calibrate spaam`.
  EXPECT_EQ(calibration::read_spaam_points(dir / "calibration" / "spaam-alignments.csv").size(),
            8u);
}

TEST_F(RecalibrationE2e, AlignmentsWorseThanTheThresholdAreDiscardedAndTheOldCalibrationStays) {
  Script script;
  script.noise_px = 6.0;
  script.seed = 3;
  const std::string log = run(script);
  ASSERT_EQ(last.rfind("discarded: RMS ", 0), 0u) << log;
  EXPECT_NE(log.find("is above recalibration.max_rms_px 2.50 px; keeping the calibration in force"),
            std::string::npos)
      << log;
  EXPECT_EQ(read_file(file), before) << "the calibration in force is untouched";
  EXPECT_FALSE(fs::exists(dir / "calibration" / "history")) << "nothing was committed";
  EXPECT_EQ(log.find("calibration reloaded"), std::string::npos) << log;
}

TEST_F(RecalibrationE2e, ALongPressCancelsAndTheOldCalibrationStays) {
  Script script;
  script.cancel_at = 4;
  const std::string log = run(script);
  EXPECT_EQ(last, "cancelled by the button (long press) at target 5 of 8") << log;
  EXPECT_EQ(alignments_used, 4);
  EXPECT_EQ(read_file(file), before);
  EXPECT_FALSE(fs::exists(dir / "calibration" / "spaam-alignments.csv"));
}

}  // namespace
}  // namespace ostd::test
