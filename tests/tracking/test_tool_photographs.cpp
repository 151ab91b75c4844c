// An independent check of the two-body tracking and the pivot calibration, made without
// ostd's simulator: the jaw's marker and the handpiece's two markers printed on cards and
// texture-mapped onto a real photograph (daemon/bench/warped_marker_frames.hpp), the
// handpiece swung about a divot by poses made here with Eigen alone.
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "daemon/bench/independent_experiment.hpp"
#include "daemon/bench/warped_marker_frames.hpp"
#include "daemon/model/pivot_solver.hpp"
#include "daemon/model/transform.hpp"
#include "daemon/tracking/marker_tracker.hpp"

namespace ostd::tracking {
namespace {

constexpr double kRad = std::numbers::pi / 180.0;

// The tool as the shipped tool file has it: markers 10 and 11 of 25 mm at x = ∓21 mm of
// the tool frame, the tip 90 mm behind the card and 40 mm up it.
const Eigen::Vector3d kTip(0, 40, -90);
config::LayoutMarker tool_marker(int id, double x) {
  config::LayoutMarker m;
  m.id = id;
  m.size_mm = 25;
  m.T_case_marker = {1, 0, 0, x, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  return m;
}

TEST(ToolOnPhotographs, BothBodiesAndThePivotFromWarpedPrints) {
  const bench::WarpedCamera camera = bench::paper_camera(640, 480);
  std::vector<cv::Mat> backgrounds;
  try {
    backgrounds = bench::load_backgrounds(bench::opencv_sample_images(), 640, 480,
                                          bench::default_background_names());
  } catch (const std::exception& e) {
    GTEST_SKIP() << e.what();
  }
  bench::PrintedMarker jaw_print;  // id 0, 50 mm
  bench::PrintedMarker left_print, right_print;
  left_print.id = 10;
  right_print.id = 11;
  left_print.side_mm = right_print.side_mm = 25;
  bench::WarpedMarkerRenderer jaw(camera, jaw_print), left(camera, left_print),
      right(camera, right_print);

  config::TrackingConfig tracking;
  MarkerTracker tracker(tracking, camera.intrinsics, camera.distortion, tracker_options(tracking),
                        {}, {tool_marker(10, -21), tool_marker(11, 21)});

  // The jaw square-on 400 mm ahead and below; the divot on its right.
  const Eigen::Matrix4d T_cam_jaw =
      model::make_rigid(Eigen::AngleAxisd(10 * kRad, Eigen::Vector3d::UnitX()) *
                            Eigen::Vector3d(1, -1, -1).asDiagonal(),
                        Eigen::Vector3d(-30, -90, 420));
  const Eigen::Vector3d divot_jaw(45, -75, 0);
  bench::WarpedImaging clean;
  clean.blur_sigma_px = 0;
  clean.noise_sigma = 0;
  bench::WarpedImaging last;  // blur 0.6, noise 2: once, over the whole picture

  std::vector<TrackResult> results;
  std::vector<Eigen::Matrix4d> in_jaw;
  double worst_jaw_mm = 0, worst_tool_mm = 0;
  int both = 0;
  constexpr int kFrames = 48;
  cv::Mat a, b, frame;
  for (int i = 0; i < kFrames; ++i) {
    // Two turns round a cone of 20°, then of 10°, turning about the axis by ±8°.
    const double phi =
        4 * std::numbers::pi * static_cast<double>(i % (kFrames / 2)) / (kFrames / 2.0);
    const double cone = (i < kFrames / 2 ? 20.0 : 10.0) * kRad;
    const Eigen::Matrix3d R_jaw_tool =
        Eigen::AngleAxisd(cone, Eigen::Vector3d(std::cos(phi), std::sin(phi), 0))
            .toRotationMatrix() *
        Eigen::AngleAxisd(8 * kRad * std::sin(phi), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const Eigen::Matrix4d T_jaw_tool = model::make_rigid(R_jaw_tool, divot_jaw - R_jaw_tool * kTip);
    const Eigen::Matrix4d T_cam_tool = T_cam_jaw * T_jaw_tool;
    // The marker at x along the card (a Matrix4d, not an expression of a local).
    const auto at = [&](double x) -> Eigen::Matrix4d {
      Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
      T(0, 3) = x;
      return T_cam_tool * T;
    };
    const cv::Mat& background = backgrounds[static_cast<std::size_t>(i) % backgrounds.size()];
    jaw.render(T_cam_jaw, background, clean, 0, a);
    left.render(at(-21), a, clean, 0, b);
    right.render(at(21), b, last, static_cast<uint64_t>(i) + 1, frame);
    tracker.track_all(frame, 33333 * i, results);
    if (!(results[0].verified && results[1].verified)) continue;
    ++both;
    worst_jaw_mm = std::max(
        worst_jaw_mm,
        (results[0].T_cam_marker.topRightCorner<3, 1>() - T_cam_jaw.topRightCorner<3, 1>()).norm());
    worst_tool_mm = std::max(worst_tool_mm, (results[1].T_cam_marker.topRightCorner<3, 1>() -
                                             T_cam_tool.topRightCorner<3, 1>())
                                                .norm());
    if (!results[0].ambiguous && !results[1].ambiguous)
      in_jaw.push_back(model::invert_rigid(results[0].T_cam_marker) * results[1].T_cam_marker);
  }
  model::PivotOptions options;
  options.min_frames = 20;
  const model::PivotResult r = model::solve_pivot(in_jaw, options);
  std::printf(
      "photographs: both bodies in %d of %d frames, worst jaw %.2f mm, tool %.2f mm; "
      "pivot on %d: tip error %.3f mm, RMS %.3f mm\n",
      both, kFrames, worst_jaw_mm, worst_tool_mm, r.frames, (r.tip_tool - kTip).norm(), r.rms_mm);
  EXPECT_GE(both, kFrames * 9 / 10);
  EXPECT_LT(worst_jaw_mm, 2.0);
  EXPECT_LT(worst_tool_mm, 2.0);
  ASSERT_TRUE(r.ok()) << r.problem;
  EXPECT_LT((r.tip_tool - kTip).norm(), 1.5);
  EXPECT_LT((r.pivot_ref - divot_jaw).norm(), 1.5);
}

}  // namespace
}  // namespace ostd::tracking
