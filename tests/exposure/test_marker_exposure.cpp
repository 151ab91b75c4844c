// ostd's exposure loop on the simulated camera, whose exposure time and gain act on the
// picture as a sensor's do: the marker's levels as measured, the loop bringing a clipped
// or a dim marker into its band (and the clipped marker's depth error down with it),
// manual settings, and a loop that holds when there is no marker. The same loop on a
// V4L2 device's real controls is tests/vm/test_vm_exposure.cpp (`make vm-test`).
#include <cmath>
#include <cstdio>
#include <sstream>

#include <gtest/gtest.h>

#include "daemon/bench/sim_frames.hpp"
#include "daemon/capture/sim_scene.hpp"
#include "daemon/capture/sim_source.hpp"
#include "daemon/exposure/marker_exposure.hpp"
#include "daemon/tracking/marker_tracker.hpp"

namespace ostd::exposure {
namespace {

config::SimConfig still(double exposure, double noise = 2.0) {
  config::SimConfig sim;
  sim.path = "static";
  sim.exposure = exposure;
  sim.noise_sigma = noise;
  return sim;
}

struct LoopRun {
  MarkerLevels first, last;
  double first_depth_error_mm = 0, last_depth_error_mm = 0;
  double exposure_us = 0, gain = 0;
  uint64_t changes = 0;
};

// `frames` frames of the still marker through tracker and loop.
LoopRun run(const config::SimConfig& sim, const config::ExposureConfig& cfg, int frames,
            std::ostream& log) {
  config::CameraConfig cam;
  cam.loop = true;
  capture::SimSource source(cam, sim, config::TrackingConfig{});
  tracking::MarkerTracker tracker(config::TrackingConfig{}, bench::intrinsics_of(sim),
                                  model::Distortion{});
  ExposureLoop loop(cfg, marker_cells("DICT_4X4_50"), log);
  loop.on_open(source);
  LoopRun r;
  for (int i = 0; i < frames; ++i) {
    const capture::Frame f = *source.next();
    const tracking::TrackResult t = tracker.track(f.gray, f.t_capture_us);
    EXPECT_TRUE(t.detected) << "frame " << i;
    loop.update(f, t, source);
    const double depth = std::abs(t.T_cam_marker(2, 3) - (*f.T_cam_marker_truth)(2, 3));
    if (i == 0) {
      r.first = *loop.last_levels();
      r.first_depth_error_mm = depth;
    }
    r.last = *loop.last_levels();
    r.last_depth_error_mm = depth;
  }
  r.exposure_us = loop.exposure_us();
  r.gain = loop.gain();
  r.changes = loop.changes();
  // The figures the README quotes.
  std::printf(
      "sim exposure %.2f: white %.0f -> %.0f, black %.1f -> %.1f, clipped %.0f%% -> %.0f%%, "
      "depth error %.2f -> %.2f mm, exposure %.0f us, gain %.2f, %llu changes\n",
      sim.exposure, r.first.white, r.last.white, r.first.black, r.last.black, 100 * r.first.clipped,
      100 * r.last.clipped, r.first_depth_error_mm, r.last_depth_error_mm, r.exposure_us, r.gain,
      static_cast<unsigned long long>(r.changes));
  return r;
}

TEST(MeasureMarker, ReadsTheQuietZoneWhiteAndTheBorderBlack) {
  const config::SimConfig sim = still(1.0, 0.0);
  capture::SimScene scene(640, 480, sim, config::TrackingConfig{});
  cv::Mat radiance, gray;
  scene.render(capture::sim_marker_pose(sim, 0), radiance);
  radiance.convertTo(gray, CV_8U);
  tracking::MarkerTracker tracker(config::TrackingConfig{}, bench::intrinsics_of(sim),
                                  model::Distortion{});
  const tracking::TrackResult t = tracker.track(gray, 0);
  ASSERT_TRUE(t.detected);
  const std::optional<MarkerLevels> m =
      measure_marker(gray, t.corners, marker_cells("DICT_4X4_50"));
  ASSERT_TRUE(m);
  // The scene's materials: white 0.93, black 0.06 of full scale.
  EXPECT_NEAR(m->white, 0.93 * 255, 1.0);
  EXPECT_NEAR(m->black, 0.06 * 255, 1.0);
  EXPECT_EQ(m->clipped, 0.0);
  EXPECT_EQ(m->samples, 48);
  // Off the image: nothing to say.
  std::array<cv::Point2f, 4> outside = t.corners;
  for (auto& p : outside) p += cv::Point2f(2000, 0);
  EXPECT_FALSE(measure_marker(gray, outside, 6));
  EXPECT_EQ(marker_cells("DICT_6X6_250"), 8);
  EXPECT_THROW(marker_cells("DICT_9X9"), Error);
}

TEST(ExposureLoop, BringsAClippedWhiteBelowSaturationAndFixesTheDepth) {
  std::ostringstream log;
  const LoopRun r = run(still(1.3), config::ExposureConfig{}, 40, log);
  EXPECT_GT(r.first.clipped, 0.5) << "the bright light clips the white at first";
  EXPECT_EQ(r.last.clipped, 0.0);
  EXPECT_LE(r.last.white, 245.0);
  EXPECT_GE(r.last.white, 170.0);
  EXPECT_GE(r.last.black, 12.0) << "the black stays above the noise floor";
  EXPECT_LT(r.exposure_us, capture::SimSource::kNominalExposureUs);
  EXPECT_EQ(r.gain, 1.0) << "darker by exposure time; the gain was already at its lowest";
  // The README's 2.8 mm of clipped whites: gone once the white is below saturation.
  EXPECT_GT(r.first_depth_error_mm, 1.0);
  EXPECT_LT(r.last_depth_error_mm, 0.5);
  EXPECT_NE(log.str().find("ostd: exposure: marker white 255"), std::string::npos) << log.str();
}

TEST(ExposureLoop, BrightensADimMarkerByExposureUpToItsLimitThenByGain) {
  std::ostringstream log;
  config::ExposureConfig cfg;
  cfg.max_exposure_us = 15000;
  const LoopRun r = run(still(0.3), cfg, 40, log);
  EXPECT_LT(r.first.white, 80.0);
  EXPECT_GE(r.last.white, 170.0);
  EXPECT_LE(r.last.white, 245.0);
  EXPECT_EQ(r.exposure_us, 15000.0) << "exposure first, up to max_exposure_us";
  EXPECT_GT(r.gain, 1.0) << "then the gain";
}

TEST(ExposureLoop, AWellExposedMarkerIsLeftAlone) {
  std::ostringstream log;
  const LoopRun r = run(still(1.0), config::ExposureConfig{}, 20, log);
  EXPECT_EQ(r.changes, 0u);
  EXPECT_EQ(r.exposure_us, capture::SimSource::kNominalExposureUs);
}

TEST(ExposureLoop, ManualSetsTheConfiguredExposureAndGainAndNeverChangesThem) {
  std::ostringstream log;
  config::ExposureConfig cfg;
  cfg.mode = "manual";
  cfg.exposure_us = 5000;
  cfg.gain = 2;
  const LoopRun r = run(still(1.3), cfg, 10, log);
  EXPECT_EQ(r.exposure_us, 5000.0);
  EXPECT_EQ(r.gain, 2.0);
  EXPECT_EQ(r.changes, 0u);
  // Half the light, twice the gain: the clipped white of 1.3 stays clipped.
  EXPECT_GT(r.last.clipped, 0.0);
}

TEST(ExposureLoop, WithoutAMarkerTheSettingsHold) {
  std::ostringstream log;
  config::CameraConfig cam;
  capture::SimSource source(cam, still(1.3), config::TrackingConfig{});
  ExposureLoop loop(config::ExposureConfig{}, 6, log);
  loop.on_open(source);
  const capture::Frame f = *source.next();
  tracking::TrackResult none;  // not detected
  for (int i = 0; i < 10; ++i) loop.update(f, none, source);
  EXPECT_EQ(loop.changes(), 0u);
  EXPECT_FALSE(loop.last_levels());
}

}  // namespace
}  // namespace ostd::exposure
