// The tracker on frames made without the simulator (daemon/bench/warped_marker_frames:
// markers texture-mapped onto Debian's photographs), each frame bounded on its own: a
// pose drawn as right must be right, whatever came before it.
#include <gtest/gtest.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "daemon/bench/independent_experiment.hpp"
#include "daemon/config/config.hpp"
#include "daemon/tracking/marker_tracker.hpp"

namespace ostd::bench {
namespace {

struct Counts {
  int visible = 0, detected = 0, drawn = 0, flagged = 0, wrong_tilt = 0, baseline_wrong_tilt = 0;
  double lateral_sq = 0, depth_sq = 0;
  int measured = 0;
  double lateral_rms() const { return measured ? std::sqrt(lateral_sq / measured) : 0; }
  double depth_rms() const { return measured ? std::sqrt(depth_sq / measured) : 0; }
};

// Every frame drawn as right (verified, not ambiguous) within `max_mm` and `max_deg` of the
// truth; the counts for the bounds on the whole set.
Counts check_every_frame(const IndependentResult& r, double max_mm, double max_deg) {
  Counts c;
  for (std::size_t i = 0; i < r.frames.size(); ++i) {
    const FrameOutcome& f = r.frames[i];
    if (!f.visible) continue;
    ++c.visible;
    c.detected += f.detected;
    if (f.detected && f.verified) {
      ++c.measured;
      c.lateral_sq += f.lateral_mm * f.lateral_mm;
      c.depth_sq += f.depth_mm * f.depth_mm;
      c.wrong_tilt += f.normal_deg > kWrongTiltDeg;
    }
    if (f.baseline_detected) c.baseline_wrong_tilt += f.baseline_normal_deg > kWrongTiltDeg;
    if (f.confident()) {
      ++c.drawn;
      EXPECT_LT(std::hypot(f.lateral_mm, f.depth_mm), max_mm)
          << r.name << " frame " << i << " (" << to_string(f.event) << ") drawn as right";
      EXPECT_LT(f.rotation_deg, max_deg)
          << r.name << " frame " << i << " (" << to_string(f.event) << ") drawn as right";
    } else if (f.detected) {
      ++c.flagged;
    }
  }
  std::printf(
      "%s: %d frames with the marker, %d found, %d drawn, %d flagged; lateral %.3f mm "
      "RMS, depth %.3f mm RMS; wrong tilt %d (OpenCV %d)\n",
      r.name.c_str(), c.visible, c.detected, c.drawn, c.flagged, c.lateral_rms(), c.depth_rms(),
      c.wrong_tilt, c.baseline_wrong_tilt);
  return c;
}

tracking::TrackerOptions daemon_options() {
  return tracking::tracker_options(config::TrackingConfig{});
}

// The set-up where a frame carried over from the one before came out 57 mm too far with a
// small residual and no flag: every frame a new pose, tracked in order.
TEST(IndependentFrames, UnrelatedFramesAreRightOrFlagged) {
  const IndependentSetup setup = standard_independent_setups(60)[0];
  const IndependentResult r = run_independent(setup, config::TrackingConfig{}, daemon_options());
  const Counts c = check_every_frame(r, kGrossMm, kGrossDeg);
  EXPECT_EQ(c.detected, c.visible);
  EXPECT_GE(c.drawn, c.visible * 9 / 10) << "flagging everything would pass the bounds too";
  EXPECT_LT(c.lateral_rms(), 0.05);
  EXPECT_LT(c.depth_rms(), 0.5);
  EXPECT_LE(c.wrong_tilt, c.baseline_wrong_tilt);
}

// A head moving smoothly, with jumps to unrelated poses, dropped frames and the marker
// covered and uncovered: the motion model starts afresh where the past is no evidence and
// carries on where it is.
TEST(IndependentFrames, JumpsDropsAndACoveredMarker) {
  IndependentSetup setup = standard_independent_setups(150)[1];
  const IndependentResult r = run_independent(setup, config::TrackingConfig{}, daemon_options());
  const Counts c = check_every_frame(r, kGrossMm, kGrossDeg);
  EXPECT_EQ(c.detected, c.visible);
  const double max_gap_us = tracking::MotionLimits{}.max_gap_ms * 1000;
  int jumps = 0, smooth = 0, smooth_continued = 0, gaps = 0;
  for (std::size_t i = 0; i < r.frames.size(); ++i) {
    const FrameOutcome& f = r.frames[i];
    if (!f.visible) {
      EXPECT_FALSE(f.detected) << "frame " << i << ": nothing to see, yet a marker";
      continue;
    }
    if (!f.detected) continue;
    if (f.event == SequenceEvent::kJump || f.event == SequenceEvent::kUncoveredElsewhere) {
      ++jumps;
      EXPECT_FALSE(f.continued) << "frame " << i << " (" << to_string(f.event)
                                << ") taken for the pose before it";
    }
    if (static_cast<double>(f.since_previous_visible_us) > max_gap_us) {
      ++gaps;
      EXPECT_FALSE(f.continued) << "frame " << i << " continued across "
                                << f.since_previous_visible_us / 1000 << " ms";
    }
    if (f.event == SequenceEvent::kSmooth) {
      ++smooth;
      smooth_continued += f.continued;
    }
  }
  std::printf("jumps %d, gaps longer than %.0f ms %d, smooth frames continued %d of %d\n", jumps,
              max_gap_us / 1000, gaps, smooth_continued, smooth);
  // The sequence must hold every kind of event, or this test proves less than it says.
  EXPECT_GE(jumps, 5);
  EXPECT_GE(gaps, 3);
  EXPECT_GE(smooth_continued, smooth * 95 / 100);
}

// Other dictionaries, sizes, distances, a 1280×720 camera and a distorting lens: a pose
// drawn as right is within 0.5 % of the distance and 2°, and the single-frame tilt is no
// more often wrong than OpenCV's.
struct Variant {
  std::string name;
  int width, height;
  std::string dictionary;
  int id;
  double side_mm, min_mm, max_mm, noise, blur;
  double k1, k2;
};

class IndependentVariants : public ::testing::TestWithParam<Variant> {};

TEST_P(IndependentVariants, ArePoseRightOrFlagged) {
  const Variant& v = GetParam();
  IndependentSetup s;
  s.name = v.name;
  s.camera = paper_camera(v.width, v.height);
  s.camera.distortion.k1 = v.k1;
  s.camera.distortion.k2 = v.k2;
  s.marker.dictionary = v.dictionary;
  s.marker.id = v.id;
  s.marker.side_mm = v.side_mm;
  s.range.min_distance_mm = v.min_mm;
  s.range.max_distance_mm = v.max_mm;
  s.imaging.noise_sigma = v.noise;
  s.imaging.blur_sigma_px = v.blur;
  s.imaging.supersampling = 3;
  s.frames = 30;
  s.seed = 100 + static_cast<uint64_t>(v.id);
  const IndependentResult r = run_independent(s, config::TrackingConfig{}, daemon_options());
  const Counts c = check_every_frame(r, 0.005 * v.max_mm, kGrossDeg);
  EXPECT_GE(c.detected, c.visible * 9 / 10);
  EXPECT_LE(c.wrong_tilt, c.baseline_wrong_tilt);
}

INSTANTIATE_TEST_SUITE_P(
    DictionariesSizesAndLenses, IndependentVariants,
    ::testing::Values(Variant{"5x5 30 mm near, barrel lens", 640, 480, "DICT_5X5_100", 42, 30, 220,
                              300, 2, 0.6, -0.25, 0.08},
                      Variant{"AprilTag 80 mm at 0.6-0.9 m, 1280x720", 1280, 720,
                              "DICT_APRILTAG_36h11", 5, 80, 600, 900, 2, 1.2, 0, 0},
                      Variant{"4x4 50 mm at 700 mm, noise 4, blur 1", 640, 480, "DICT_4X4_50", 3,
                              50, 700, 700, 4, 1.0, 0, 0}),
    [](const ::testing::TestParamInfo<Variant>& info) {
      std::string n;
      for (char ch : info.param.name) n += std::isalnum(static_cast<unsigned char>(ch)) ? ch : '_';
      return n;
    });

}  // namespace
}  // namespace ostd::bench
