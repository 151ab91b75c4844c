// The marker tracker on frames whose true pose is known.
#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/Geometry>
#include <opencv2/aruco.hpp>

#include "daemon/capture/frame_source.hpp"
#include "daemon/common/error.hpp"
#include "daemon/tracking/marker_tracker.hpp"

namespace ostd::tracking {
namespace {

model::Intrinsics table1() {
  model::Intrinsics k;
  k.fx = 520.7812;
  k.fy = 520.6107;
  k.cx = 330.9274;
  k.cy = 237.5057;
  k.skew = -0.1944;
  return k;
}

double rotation_error_deg(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  const Eigen::Matrix3d d = a.topLeftCorner<3, 3>().transpose() * b.topLeftCorner<3, 3>();
  return Eigen::AngleAxisd(d).angle() * 180.0 / M_PI;
}

// A marker pasted square-on into a white image, independent of the simulator: with no
// skew, f = 500 and the marker N px wide, its depth is f·S/N exactly and its centre
// follows from where it was pasted (OpenCV pixel centres are integer coordinates, so
// a block starting at column x0 has its left edge at x0 - 0.5).
TEST(MarkerTracker, RecoversThePoseOfAPastedFrontalMarker) {
  model::Intrinsics k;
  k.fx = k.fy = 500.0;
  k.cx = 319.5;
  k.cy = 239.5;
  const int n = 100;  // marker side in pixels, black border included
  const int x0 = 150;
  const int y0 = 120;
  cv::Mat image(480, 640, CV_8UC1, cv::Scalar(255));
  cv::Mat marker;
  cv::aruco::drawMarker(cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50), 0, n, marker,
                        1);
  marker.copyTo(image(cv::Rect(x0, y0, n, n)));

  config::TrackingConfig cfg;  // DICT_4X4_50, id 0, 50 mm
  MarkerTracker tracker(cfg, k, model::Distortion{});
  const TrackResult r = tracker.track(image);
  ASSERT_TRUE(r.detected);
  EXPECT_EQ(r.marker_id, 0);
  const double z = k.fx * cfg.marker_size_mm / n;
  const double u_centre = x0 - 0.5 + n / 2.0;
  const double v_centre = y0 - 0.5 + n / 2.0;
  // Sharp, noise-free edges: sub-pixel corners are good to about 0.05 px (the detector's
  // refinement pulls them slightly inwards), so the marker centre's direction is good
  // to 0.05 px / f = 1e-4, and the depth to z·(2·0.05)/n ≈ 0.25 mm → 0.5 mm. The lateral
  // position in mm inherits the depth's relative error, so it is checked as a direction.
  const Eigen::Vector3d t = r.T_cam_marker.topRightCorner<3, 1>();
  EXPECT_NEAR(t.x() / t.z(), (u_centre - k.cx) / k.fx, 1e-4);
  EXPECT_NEAR(t.y() / t.z(), (v_centre - k.cy) / k.fy, 1e-4);
  EXPECT_NEAR(t.z(), z, 0.5);
  // Square-on: marker x = camera x, marker y = camera -y, marker z = camera -z.
  Eigen::Matrix4d frontal = Eigen::Matrix4d::Identity();
  frontal.topLeftCorner<3, 3>() = Eigen::Vector3d(1, -1, -1).asDiagonal();
  EXPECT_LT(rotation_error_deg(r.T_cam_marker, frontal), 2.0);
  EXPECT_LT(r.reprojection_error_px, 0.2);
}

TEST(MarkerTracker, AFrameWithoutTheMarkerIsNotDetected) {
  cv::Mat image(480, 640, CV_8UC1, cv::Scalar(128));
  MarkerTracker tracker(config::TrackingConfig{}, table1(), model::Distortion{});
  const TrackResult r = tracker.track(image);
  EXPECT_FALSE(r.detected);
  EXPECT_TRUE(r.marker_ids.empty());
}

TEST(MarkerTracker, AMarkerNotOfTheCaseCarriesNoPose) {
  cv::Mat image(480, 640, CV_8UC1, cv::Scalar(255));
  cv::Mat marker;
  cv::aruco::drawMarker(cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50), 7, 120, marker,
                        1);
  marker.copyTo(image(cv::Rect(200, 150, 120, 120)));
  MarkerTracker tracker(config::TrackingConfig{}, table1(), model::Distortion{});
  const TrackResult r = tracker.track(image);
  EXPECT_FALSE(r.detected);
  ASSERT_EQ(r.marker_ids.size(), 1u);
  EXPECT_EQ(r.marker_ids[0], 7);
}

TEST(MarkerTracker, UnknownDictionaryIsRefusedByName) {
  config::TrackingConfig cfg;
  cfg.dictionary = "DICT_9X9_1";
  try {
    MarkerTracker tracker(cfg, table1(), model::Distortion{});
    FAIL() << "accepted an unknown dictionary";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("DICT_9X9_1"), std::string::npos) << e.what();
  }
}

// The paper's section 5.4 on the simulator: 50 mm marker at 400 mm, Table 1 camera at
// 640×480, default sensor noise (σ = 2 grey levels) and blur (σ = 0.6 px). The marker
// is about 65 px wide. Bounds, from first-order error propagation with a corner noise
// of about 0.1 px after sub-pixel refinement, and a margin of about 5×:
// - lateral: Z·δu/f = 400·0.1/520 ≈ 0.08 mm → 0.5 mm;
// - depth: Z·δw/w ≈ 400·0.14/65 ≈ 0.9 mm → 4 mm;
// - rotation: a frontal square is the planar pose's worst case (its tilt is weakly
//   observable: δθ ≈ δu·Z/(f·S/2)·… ≈ 1–2°) → 5°.
// Issue 4 tightens these; here they catch a wrong convention, a wrong corner order or
// units, any of which give errors of centimetres or tens of degrees.
TEST(MarkerTracker, PoseOnTheSimulatedXyTableIsWithinBounds) {
  config::CameraConfig camera;
  config::SimConfig sim;
  config::TrackingConfig tracking;
  std::unique_ptr<capture::FrameSource> source =
      capture::open_source("sim:", camera, sim, tracking);
  MarkerTracker tracker(tracking, table1(), model::Distortion{});
  int frames = 0;
  double worst_lateral = 0;
  double worst_depth = 0;
  double worst_rotation = 0;
  while (std::optional<capture::Frame> frame = source->next()) {
    ASSERT_TRUE(frame->T_cam_marker_truth);
    const TrackResult r = tracker.track(frame->gray);
    ASSERT_TRUE(r.detected) << "frame " << frame->sequence;
    const Eigen::Matrix4d& truth = *frame->T_cam_marker_truth;
    const Eigen::Vector3d d = r.T_cam_marker.topRightCorner<3, 1>() - truth.topRightCorner<3, 1>();
    worst_lateral = std::max({worst_lateral, std::abs(d.x()), std::abs(d.y())});
    worst_depth = std::max(worst_depth, std::abs(d.z()));
    worst_rotation = std::max(worst_rotation, rotation_error_deg(r.T_cam_marker, truth));
    ++frames;
  }
  EXPECT_GT(frames, 100) << "the xy-table sweep";
  EXPECT_LT(worst_lateral, 0.5);
  EXPECT_LT(worst_depth, 4.0);
  EXPECT_LT(worst_rotation, 5.0);
  RecordProperty("worst_lateral_mm", std::to_string(worst_lateral));
  RecordProperty("worst_depth_mm", std::to_string(worst_depth));
  RecordProperty("worst_rotation_deg", std::to_string(worst_rotation));
}

}  // namespace
}  // namespace ostd::tracking
