// Two rigid bodies in the same frames: the jaw's case and the handpiece's marker card,
// one marker detection feeding a pose of each, either lost alone; and the pivot
// calibration on the simulated camera's swinging handpiece, against the tip it was
// rendered with.
#include <array>
#include <cmath>
#include <numbers>
#include <optional>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "daemon/capture/sim_scene.hpp"
#include "daemon/capture/sim_source.hpp"
#include "daemon/capture/sim_tool.hpp"
#include "daemon/common/error.hpp"
#include "daemon/config/config.hpp"
#include "daemon/config/tool_parser.hpp"
#include "daemon/model/pivot_solver.hpp"
#include "daemon/model/transform.hpp"
#include "daemon/tracking/marker_tracker.hpp"

namespace ostd::tracking {
namespace {

const std::filesystem::path kSourceDir = OSTD_SOURCE_DIR;

// The simulated camera's own intrinsics (by default the paper's Table 1), so that the
// tracker sees the frames through the camera that made them.
model::Intrinsics camera_of(const config::SimConfig& sim) {
  const std::array<double, 5>& k = sim.intrinsics;  // fx, skew, cx, fy, cy
  model::Intrinsics in;
  in.fx = k[0];
  in.skew = k[1];
  in.cx = k[2];
  in.fy = k[3];
  in.cy = k[4];
  return in;
}

config::Tool shipped_tool() {
  const config::Parsed<config::Tool> parsed =
      config::parse_tool_file(kSourceDir / "config" / "tools" / "handpiece.toml", "DICT_4X4_50");
  if (!parsed.value) throw Error(parsed.problems.front().to_string());
  return *parsed.value;
}

double position_error_mm(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  return (a.topRightCorner<3, 1>() - b.topRightCorner<3, 1>()).norm();
}

struct Rig {
  explicit Rig(const std::string& path, int frames_per_step = 3)
      : tool(capture::SimTool::from(shipped_tool(), std::nullopt)) {
    sim.path = path;
    sim.frames_per_step = frames_per_step;
    cam.loop = false;
  }
  config::CameraConfig cam;
  config::SimConfig sim;
  config::TrackingConfig tracking;  // DICT_4X4_50, the jaw's marker 0, 50 mm
  capture::SimTool tool;
  MarkerTracker tracker() const {
    return MarkerTracker(tracking, camera_of(sim), model::Distortion{}, tracker_options(tracking),
                         {}, tool.markers);
  }
};

TEST(ToolTracking, BothBodiesAreTrackedInOneFrame) {
  Rig rig("pivot");
  capture::SimSource source(rig.cam, rig.sim, rig.tracking, {}, &rig.tool);
  MarkerTracker tracker = rig.tracker();
  ASSERT_TRUE(tracker.has_tool());
  std::vector<TrackResult> results;
  int both = 0, frames = 0;
  double worst_jaw_mm = 0, worst_tool_mm = 0, worst_tool_deg = 0;
  while (std::optional<capture::Frame> f = source.next()) {
    ++frames;
    ASSERT_TRUE(f->T_cam_tool_truth.has_value());
    tracker.track_all(f->gray, f->t_capture_us, results);
    ASSERT_EQ(results.size(), 2u);
    if (!(results[0].verified && results[1].verified)) continue;
    ++both;
    EXPECT_EQ(results[0].marker_id, 0);
    EXPECT_TRUE(results[1].marker_id == 10 || results[1].marker_id == 11);
    worst_jaw_mm =
        std::max(worst_jaw_mm, position_error_mm(results[0].T_cam_marker, *f->T_cam_marker_truth));
    worst_tool_mm =
        std::max(worst_tool_mm, position_error_mm(results[1].T_cam_marker, *f->T_cam_tool_truth));
    if (!results[1].ambiguous) {
      worst_tool_deg = std::max(
          worst_tool_deg, model::rotation_angle_deg(results[1].T_cam_marker, *f->T_cam_tool_truth));
    }
  }
  EXPECT_EQ(frames, 3 * 17);
  // Every frame shows both; a pose may be refused now and then, never most of them.
  EXPECT_GE(both, frames * 9 / 10) << "of " << frames;
  EXPECT_LT(worst_jaw_mm, 2.0);
  EXPECT_LT(worst_tool_mm, 2.0);
  EXPECT_LT(worst_tool_deg, 2.0);
}

TEST(ToolTracking, TheJawIsTrackedWithTheToolOutOfView) {
  Rig rig("static", 2);  // the paths that do not move the tool leave it out of view
  capture::SimSource source(rig.cam, rig.sim, rig.tracking, {}, &rig.tool);
  MarkerTracker tracker = rig.tracker();
  std::vector<TrackResult> results;
  int frames = 0;
  while (std::optional<capture::Frame> f = source.next()) {
    ++frames;
    EXPECT_FALSE(f->T_cam_tool_truth.has_value());
    tracker.track_all(f->gray, f->t_capture_us, results);
    EXPECT_TRUE(results[0].detected && results[0].verified) << "frame " << frames;
    EXPECT_FALSE(results[1].detected) << "frame " << frames;
    EXPECT_EQ(results[1].T_cam_marker, Eigen::Matrix4d::Identity());
    // track() gives the jaw's and keeps the tool's of the same frame.
    EXPECT_LT(position_error_mm(results[0].T_cam_marker, *f->T_cam_marker_truth), 2.0);
  }
  EXPECT_EQ(frames, 2 * 17);
}

// The jaw's plate out of view (its markers hidden), the tool in front of the camera.
TEST(ToolTracking, TheToolIsTrackedWithTheJawHidden) {
  Rig rig("pivot");
  rig.sim.noise_sigma = 2.0;
  capture::SimScene jaw(rig.cam.width, rig.cam.height, rig.sim, rig.tracking);
  capture::SimScene card(rig.cam.width, rig.cam.height, rig.sim, rig.tracking, rig.tool.markers,
                         capture::SimScene::Backing::kCard);
  MarkerTracker tracker = rig.tracker();
  Eigen::Matrix4d T_cam_jaw = capture::sim_marker_pose(rig.sim, 0);
  T_cam_jaw(0, 3) += 1000;  // far to the right, out of the picture
  std::vector<TrackResult> results;
  cv::Mat radiance, gray;
  for (int i = 0; i < 8; ++i) {
    // The card 320 mm ahead, turned a little more each frame.
    const Eigen::Matrix4d T_cam_tool =
        model::make_rigid((Eigen::AngleAxisd(0.05 * i, Eigen::Vector3d::UnitY()) *
                           Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()))
                                  .toRotationMatrix() *
                              Eigen::Vector3d(1, -1, -1).asDiagonal(),
                          Eigen::Vector3d(-20, 10, 320));
    jaw.render(T_cam_jaw, radiance);
    card.render_over(T_cam_tool, radiance);
    radiance.convertTo(gray, CV_8U);
    tracker.track_all(gray, 33000 * i, results);
    EXPECT_FALSE(results[0].detected) << "frame " << i;
    ASSERT_TRUE(results[1].detected && results[1].verified) << "frame " << i;
    EXPECT_EQ(results[1].markers_used, 2);
    EXPECT_LT(position_error_mm(results[1].T_cam_marker, T_cam_tool), 1.0) << "frame " << i;
  }
}

TEST(ToolTracking, ToolMarkersMustNotBeTheCases) {
  Rig rig("pivot");
  rig.tool.markers[0].id = 0;  // the jaw's marker
  EXPECT_THROW(
      {
        try {
          (void)rig.tracker();
        } catch (const Error& e) {
          EXPECT_STREQ(e.what(),
                       "tracking: the tool's marker 0 is also one of the case's; give the tool "
                       "markers of its own");
          throw;
        }
      },
      Error);
}

// The pivot calibration on the simulated camera: the tip held at sim.pivot_mm while the
// handpiece swings round cones of 20° and 10°, the tool's poses taken in the case frame.
// The fit recovers the tip the card was rendered with (the tool file's tip_mm) to within
// kTipToleranceMm, the tolerance the README states.
constexpr double kTipToleranceMm = 1.0;

TEST(ToolTracking, PivotCalibrationRecoversTheRenderedTip) {
  Rig rig("pivot", 6);  // 102 frames
  capture::SimSource source(rig.cam, rig.sim, rig.tracking, {}, &rig.tool);
  MarkerTracker tracker = rig.tracker();
  std::vector<TrackResult> results;
  std::vector<Eigen::Matrix4d> in_case;
  while (std::optional<capture::Frame> f = source.next()) {
    tracker.track_all(f->gray, f->t_capture_us, results);
    if (results[0].verified && results[1].verified && !results[1].ambiguous &&
        !results[0].ambiguous) {
      in_case.push_back(model::invert_rigid(results[0].T_cam_marker) * results[1].T_cam_marker);
    }
  }
  ASSERT_GE(in_case.size(), 80u);
  const model::PivotResult r = model::solve_pivot(in_case, {});
  ASSERT_TRUE(r.ok()) << r.problem;
  const double tip_error = (r.tip_tool - rig.tool.tip_tool).norm();
  const double divot_error =
      (r.pivot_ref - Eigen::Vector3d(rig.sim.pivot_mm[0], rig.sim.pivot_mm[1], rig.sim.pivot_mm[2]))
          .norm();
  std::printf(
      "pivot on %zu sim frames: tip error %.3f mm, divot error %.3f mm, RMS %.3f mm, "
      "swing %.1f/%.1f deg\n",
      in_case.size(), tip_error, divot_error, r.rms_mm, r.widest_span_deg, r.rotation_span_deg);
  EXPECT_LT(tip_error, kTipToleranceMm);
  EXPECT_LT(divot_error, kTipToleranceMm);
  EXPECT_GT(r.rotation_span_deg, 30);
}

}  // namespace
}  // namespace ostd::tracking
