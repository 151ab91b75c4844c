// The simulated camera is the ground truth every tracking and calibration test leans on,
// so these tests check it against OpenCV itself: ArUco must find the marker, and the
// corners it finds must sit where cv::projectPoints puts the truth pose's corners.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "daemon/capture/frame_source.hpp"
#include "daemon/capture/sim_scene.hpp"
#include "daemon/capture/sim_source.hpp"
#include "daemon/common/aruco_dictionary.hpp"
#include "daemon/common/error.hpp"

namespace ostd::capture {
namespace {

config::SimConfig sharp() {
  config::SimConfig sim;
  sim.noise_sigma = 0;
  sim.blur_sigma_px = 0;
  return sim;
}

// The truth corners in pixels. cv::projectPoints ignores the skew entry of its camera
// matrix, so it projects to distorted normalised coordinates (identity camera matrix) and
// the full K, skew included, is applied here.
std::vector<cv::Point2d> truth_corners(const Eigen::Matrix4d& T, const config::SimConfig& sim,
                                       double side_mm) {
  const double h = side_mm / 2;
  const std::vector<cv::Point3d> object{{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
  cv::Matx33d R;
  cv::Vec3d rvec, tvec;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R(r, c) = T(r, c);
    tvec[r] = T(r, 3);
  }
  cv::Rodrigues(R, rvec);
  std::vector<cv::Point2d> xd;
  cv::projectPoints(object, rvec, tvec, cv::Mat::eye(3, 3, CV_64F),
                    std::vector<double>(sim.distortion.begin(), sim.distortion.end()), xd);
  const auto& k = sim.intrinsics;  // fx, skew, cx, fy, cy
  std::vector<cv::Point2d> px;
  for (const auto& p : xd) px.emplace_back(k[0] * p.x + k[1] * p.y + k[2], k[3] * p.y + k[4]);
  return px;
}

// Detects marker `id` and returns its four corners, or an empty vector.
std::vector<cv::Point2f> detect(const cv::Mat& gray, const std::string& dictionary, int id) {
  const auto dict = cv::aruco::getPredefinedDictionary(aruco_dictionary_id(dictionary));
  auto params = cv::aruco::DetectorParameters::create();
  params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
  // The default stops refining at 0.1 px steps, coarser than what is measured here.
  params->cornerRefinementMinAccuracy = 0.001;
  params->cornerRefinementMaxIterations = 100;
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  cv::aruco::detectMarkers(gray, dict, corners, ids, params);
  for (size_t i = 0; i < ids.size(); ++i) {
    if (ids[i] == id) return corners[i];
  }
  return {};
}

// Runs the whole path and returns the largest corner error over all frames (px).
double worst_corner_error(const config::CameraConfig& cam, const config::SimConfig& sim,
                          const config::TrackingConfig& tracking, int* frames_out = nullptr) {
  SimSource src(cam, sim, tracking);
  double worst = 0;
  int frames = 0;
  while (auto f = src.next()) {
    ++frames;
    const auto found = detect(f->gray, tracking.dictionary, tracking.marker_ids.front());
    EXPECT_EQ(found.size(), 4u) << "marker not found in frame " << f->sequence;
    if (found.size() != 4) continue;
    const auto truth = truth_corners(*f->T_cam_marker_truth, sim, tracking.marker_size_mm);
    for (int c = 0; c < 4; ++c) {
      const double e = std::hypot(found[c].x - truth[c].x, found[c].y - truth[c].y);
      EXPECT_LT(e, 2.0) << "frame " << f->sequence << " corner " << c << " at (" << found[c].x
                        << ", " << found[c].y << "), truth (" << truth[c].x << ", " << truth[c].y
                        << ")";
      worst = std::max(worst, e);
    }
  }
  if (frames_out != nullptr) *frames_out = frames;
  return worst;
}

TEST(SimSource, SharpFrameCornersMatchProjectedTruthWithinPointThreePixels) {
  config::CameraConfig cam;
  config::SimConfig sim = sharp();
  sim.frames_per_step = 1;  // one frame per table position: every position is checked
  int frames = 0;
  const double worst = worst_corner_error(cam, sim, config::TrackingConfig{}, &frames);
  EXPECT_EQ(frames, 4 * sim.steps + 1);
  EXPECT_LT(worst, 0.3);
  std::printf("sharp, no distortion: worst corner error %.3f px over %d frames\n", worst, frames);
}

TEST(SimSource, DistortedTiltedFrameCornersMatchProjectedTruthWithinPointThreePixels) {
  config::CameraConfig cam;
  config::SimConfig sim = sharp();
  sim.frames_per_step = 1;
  sim.distortion = {-0.28, 0.09, 0.0012, -0.0009, 0.0};
  // A mild tilt: cornerSubPix pulls an L-corner towards the inside of the square by
  // ~0.2 px even on a perfect image, more at acute corners, and that detector bias is not
  // what this test measures (RenderedEdgesLieOnTheProjectedTruthEdges checks the
  // geometry without a detector, at a stronger tilt).
  sim.tilt_deg = {8.0, -10.0, 5.0};
  // Off-axis, where the lens distorts most: the marker lies near the image's left edge.
  sim.center_mm = {-110.0, -70.0};
  int frames = 0;
  const double worst = worst_corner_error(cam, sim, config::TrackingConfig{}, &frames);
  EXPECT_EQ(frames, 4 * sim.steps + 1);
  EXPECT_LT(worst, 0.3);
  std::printf("sharp, distorted, tilted: worst corner error %.3f px\n", worst);
}

TEST(SimSource, DefaultNoiseAndBlurKeepCornersWithinHalfAPixel) {
  config::CameraConfig cam;
  config::SimConfig sim;  // noise 2 grey levels, blur 0.6 px: the shipped defaults
  sim.frames_per_step = 1;
  const double worst = worst_corner_error(cam, sim, config::TrackingConfig{});
  EXPECT_LT(worst, 0.5);
  std::printf("default noise and blur: worst corner error %.3f px\n", worst);
}

TEST(SimSource, OtherDictionaryAndIdAreRendered) {
  config::CameraConfig cam;
  config::SimConfig sim = sharp();
  config::TrackingConfig tracking;
  tracking.dictionary = "DICT_6X6_250";
  tracking.marker_ids = {23, 5};  // the first id is the one shown
  tracking.marker_size_mm = 60;
  sim.path = "static";
  sim.steps = 0;
  const double worst = worst_corner_error(cam, sim, tracking);
  EXPECT_LT(worst, 0.3);
}

// An edge through a pixel centre must leave that pixel half covered: integer
// coordinates are pixel centres, and the box average has no half-pixel shift. Moved by a
// fraction of a pixel, the edge changes the coverage by that fraction; the sub-sample
// pattern has N distinct columns and rows, so an edge along a pixel axis is located to
// within 1/(2N) px.
TEST(SimScene, EdgesFollowThePixelCentreConvention) {
  config::SimConfig sim = sharp();
  sim.intrinsics = {500.0, 0.0, 320.0, 500.0, 240.0};
  SimScene scene(640, 480, sim, config::TrackingConfig{});
  Eigen::Matrix4d T = sim_marker_pose(sim, 0);
  cv::Mat radiance;
  const double white = 255 * SimScene::kWhite, black = 255 * SimScene::kBlack;
  const double tolerance = 0.5 / SimScene::kSubsamples + 1e-6;
  const auto white_part = [&](int v, int u) {
    return (radiance.at<float>(v, u) - black) / (white - black);
  };
  for (double shift : {0.0, 0.1, 0.2, 1.0 / 3.0, 0.45}) {
    // At 500 mm with f = 500 px, 1 mm is 1 px: with the marker centred on the optical
    // axis and moved right and down by `shift`, its left edge is at u = 295 + shift and
    // its top edge at v = 215 + shift (row 230 and column 300 cross the black border).
    T.block<3, 1>(0, 3) = Eigen::Vector3d(shift, shift, 500);
    scene.render(T, radiance);
    EXPECT_NEAR(white_part(230, 294), 1.0, 1e-6) << "shift " << shift;
    EXPECT_NEAR(white_part(230, 295), 0.5 + shift, tolerance) << "shift " << shift;
    EXPECT_NEAR(white_part(230, 296), 0.0, 1e-6) << "shift " << shift;
    EXPECT_NEAR(white_part(214, 300), 1.0, 1e-6) << "shift " << shift;
    EXPECT_NEAR(white_part(215, 300), 0.5 + shift, tolerance) << "shift " << shift;
    EXPECT_NEAR(white_part(216, 300), 0.0, 1e-6) << "shift " << shift;
  }
}

// Independent of any detector: along each scan line across a marker edge, the white
// coverage summed over the pixels is where the edge crosses that line. It must match the
// truth edge projected by cv::projectPoints, with distortion, tilt and off-axis position.
TEST(SimScene, RenderedEdgesLieOnTheProjectedTruthEdges) {
  config::SimConfig sim = sharp();
  sim.distortion = {-0.28, 0.09, 0.0012, -0.0009, 0.0};
  sim.tilt_deg = {12.0, -15.0, 8.0};
  sim.center_mm = {-110.0, -70.0};
  const double h = 25.0;  // default marker: 50 mm
  SimScene scene(640, 480, sim, config::TrackingConfig{});
  const Eigen::Matrix4d T = sim_marker_pose(sim, 0);
  cv::Mat radiance;
  scene.render(T, radiance);
  const double white = 255 * SimScene::kWhite, black = 255 * SimScene::kBlack;

  // Truth: project points of the edge A→B and find, by bisection, where it crosses the
  // scan line (row or column `c`).
  const auto project = [&](const Eigen::Vector3d& m) {
    Eigen::Matrix4d Tm = T;
    Tm.block<3, 1>(0, 3) = T.block<3, 3>(0, 0) * m + T.block<3, 1>(0, 3);
    return truth_corners(Tm, sim, 0.0)[0];  // a zero-size "marker" is the point itself
  };
  const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> edges{
      {{-h, -h, 0}, {-h, h, 0}},  // left
      {{h, -h, 0}, {h, h, 0}},    // right
      {{-h, h, 0}, {h, h, 0}},    // top
      {{-h, -h, 0}, {h, -h, 0}},  // bottom
  };
  double worst = 0, sum = 0;
  int lines = 0;
  for (const auto& [A, B] : edges) {
    double signed_sum = 0;
    int edge_lines = 0;
    const cv::Point2d pa = project(A), pb = project(B);
    const bool rows = std::abs(pb.y - pa.y) > std::abs(pb.x - pa.x);  // scan rows across it
    const double c0 = rows ? pa.y : pa.x, c1 = rows ? pb.y : pb.x;
    const int first = static_cast<int>(std::ceil(std::min(c0, c1) + 0.2 * std::abs(c1 - c0)));
    const int last = static_cast<int>(std::floor(std::max(c0, c1) - 0.2 * std::abs(c1 - c0)));
    for (int c = first; c <= last; ++c) {
      double lo = 0, hi = 1;  // parameter along A→B
      const bool increasing = c1 > c0;
      for (int it = 0; it < 60; ++it) {
        const double mid = 0.5 * (lo + hi);
        const cv::Point2d p = project(A + mid * (B - A));
        const double pc = rows ? p.y : p.x;
        if ((pc < c) == increasing)
          lo = mid;
        else
          hi = mid;
      }
      const cv::Point2d p = project(A + lo * (B - A));
      const double truth = rows ? p.x : p.y;
      const int start = static_cast<int>(std::floor(truth)) - 3, end = start + 7;
      const auto at = [&](int k) {
        return rows ? radiance.at<float>(c, k) : radiance.at<float>(k, c);
      };
      const bool white_first = at(start) > at(end);
      double covered = 0;
      for (int k = start; k <= end; ++k) {
        const double f = (at(k) - black) / (white - black);
        covered += white_first ? f : 1 - f;
      }
      const double found = start - 0.5 + covered;
      worst = std::max(worst, std::abs(found - truth));
      sum += std::abs(found - truth);
      signed_sum += found - truth;
      ++lines;
      ++edge_lines;
    }
    // A shifted or scaled edge would show as a mean offset along it.
    ASSERT_GT(edge_lines, 20);
    EXPECT_LT(std::abs(signed_sum / edge_lines), 0.005);
  }
  ASSERT_GT(lines, 100);
  std::printf("edge positions over %d scan lines: mean error %.4f px, worst %.4f px\n", lines,
              sum / lines, worst);
  EXPECT_LT(sum / lines, 0.01);
  EXPECT_LT(worst, 0.03);
}

TEST(SimScene, ExposureScalesTheSceneAndBackgroundIsDarkerThanPlate) {
  config::SimConfig sim = sharp();
  sim.exposure = 0.5;
  SimScene scene(640, 480, sim, config::TrackingConfig{});
  cv::Mat radiance;
  scene.render(sim_marker_pose(sim, 0), radiance);
  // The image's bottom corner sees the background; the plate is around the marker.
  EXPECT_NEAR(radiance.at<float>(479, 639), 0.5 * 255 * SimScene::kBackground, 1e-3);
  const auto plate_px =
      SimCamera::from(sim).project(sim_marker_pose(sim, 0).block<3, 1>(0, 3) +
                                   Eigen::Vector3d(0.0, 50.0, 0.0));  // 50 mm below centre
  EXPECT_NEAR(radiance.at<float>(static_cast<int>(std::lround(plate_px.y())),
                                 static_cast<int>(std::lround(plate_px.x()))),
              0.5 * 255 * SimScene::kPlate, 1e-3);
}

TEST(SimPath, FacingMarkerHasFlippedYAndZ) {
  config::SimConfig sim;
  const Eigen::Matrix4d T = sim_marker_pose(sim, 0);
  const Eigen::Matrix3d flipped = Eigen::Vector3d(1, -1, -1).asDiagonal();
  EXPECT_TRUE((T.block<3, 3>(0, 0).isApprox(flipped)));
  EXPECT_EQ(T.col(3), Eigen::Vector4d(0, -100, 400, 1));
  EXPECT_EQ(sim_marker_pose(sim, -3)(0, 3), -15.0);
}

TEST(SimPath, SweepGoesLeftBackThroughZeroRightAndBack) {
  EXPECT_EQ(xy_table_sweep(3), (std::vector<int>{0, -1, -2, -3, -2, -1, 0, 1, 2, 3, 2, 1, 0}));
  EXPECT_EQ(xy_table_sweep(0), (std::vector<int>{0}));
}

TEST(SimPath, XyTableVisitsPositionsInOrderHoldingEachThenEnds) {
  config::CameraConfig cam;
  cam.width = 160;  // the path, not the picture, is under test
  cam.height = 120;
  config::SimConfig sim;
  sim.steps = 3;
  sim.frames_per_step = 2;
  sim.step_mm = 5;
  SimSource src(cam, sim, config::TrackingConfig{});
  const std::vector<int> expected{0, -1, -2, -3, -2, -1, 0, 1, 2, 3, 2, 1, 0};
  for (size_t i = 0; i < expected.size() * 2; ++i) {
    auto f = src.next();
    ASSERT_TRUE(f.has_value()) << "path ended early at frame " << i;
    ASSERT_TRUE(f->T_cam_marker_truth.has_value());
    EXPECT_EQ(f->sequence, i);
    const Eigen::Matrix4d& T = *f->T_cam_marker_truth;
    EXPECT_DOUBLE_EQ(T(0, 3), 5.0 * expected[i / 2]) << "frame " << i;
    EXPECT_DOUBLE_EQ(T(1, 3), -100.0);
    EXPECT_DOUBLE_EQ(T(2, 3), 400.0);
  }
  EXPECT_FALSE(src.next().has_value());
}

TEST(SimPath, LoopingXyTableRepeatsWithoutHoldingZeroTwice) {
  config::CameraConfig cam;
  cam.width = 160;
  cam.height = 120;
  cam.loop = true;
  config::SimConfig sim;
  sim.steps = 2;
  sim.frames_per_step = 1;
  SimSource src(cam, sim, config::TrackingConfig{});
  const std::vector<int> cycle{0, -1, -2, -1, 0, 1, 2, 1};
  for (size_t i = 0; i < 3 * cycle.size(); ++i) {
    auto f = src.next();
    ASSERT_TRUE(f.has_value());
    EXPECT_DOUBLE_EQ((*f->T_cam_marker_truth)(0, 3), 5.0 * cycle[i % cycle.size()]) << i;
  }
}

TEST(SimPath, StaticHoldsStartPoseForOneSweepsWorthOfFrames) {
  config::CameraConfig cam;
  cam.width = 160;
  cam.height = 120;
  config::SimConfig sim;
  sim.path = "static";
  sim.steps = 2;
  sim.frames_per_step = 3;
  sim.tilt_deg = {10, 0, 0};
  SimSource src(cam, sim, config::TrackingConfig{});
  const Eigen::Matrix4d start = sim_marker_pose(sim, 0);
  int n = 0;
  while (auto f = src.next()) {
    EXPECT_TRUE(f->T_cam_marker_truth->isApprox(start));
    ++n;
  }
  EXPECT_EQ(n, 3 * (4 * 2 + 1));
}

TEST(SimSource, SameSeedGivesIdenticalFramesOtherSeedDoesNot) {
  config::CameraConfig cam;
  config::SimConfig sim;  // default noise
  SimSource a(cam, sim, config::TrackingConfig{});
  SimSource b(cam, sim, config::TrackingConfig{});
  sim.seed = 2;
  SimSource c(cam, sim, config::TrackingConfig{});
  cv::Mat previous;
  for (int i = 0; i < 3; ++i) {
    const auto fa = a.next(), fb = b.next(), fc = c.next();
    ASSERT_TRUE(fa && fb && fc);
    EXPECT_EQ(cv::norm(fa->gray, fb->gray, cv::NORM_INF), 0.0) << "frame " << i;
    EXPECT_GT(cv::norm(fa->gray, fc->gray, cv::NORM_L1), 0.0) << "frame " << i;
    // The pose is held, but each frame has its own noise, as a sensor's would.
    if (!previous.empty()) {
      EXPECT_GT(cv::norm(fa->gray, previous, cv::NORM_L1), 0.0);
    }
    previous = fa->gray;
  }
}

TEST(SimSource, FramesAreGreyAtCameraSizeWithMonotonicTimestamps) {
  config::CameraConfig cam;
  cam.width = 320;
  cam.height = 240;
  config::SimConfig sim;
  sim.intrinsics = {260.0, 0.0, 160.0, 260.0, 120.0};
  SimSource src(cam, sim, config::TrackingConfig{});
  EXPECT_FALSE(src.is_live());
  EXPECT_EQ(src.describe().rfind("sim: xy-table 320x240 DICT_4X4_50 id 0", 0), 0u)
      << src.describe();
  int64_t last = 0;
  for (int i = 0; i < 3; ++i) {
    const auto f = src.next();
    ASSERT_TRUE(f);
    EXPECT_EQ(f->gray.type(), CV_8UC1);
    EXPECT_EQ(f->gray.size(), cv::Size(320, 240));
    EXPECT_GT(f->t_capture_us, last);
    last = f->t_capture_us;
  }
}

TEST(SimSource, RejectsBadSettingsNamingThem) {
  config::CameraConfig cam;
  auto message = [&](config::SimConfig sim, config::TrackingConfig tracking) {
    try {
      SimSource src(cam, sim, tracking);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  config::SimConfig sim;
  config::TrackingConfig tracking;
  sim.path = "circle";
  EXPECT_NE(message(sim, tracking).find("unknown path \"circle\""), std::string::npos);
  sim = {};
  tracking.dictionary = "DICT_9X9_1";
  EXPECT_NE(message(sim, tracking).find("DICT_4X4_50"), std::string::npos);
  tracking = {};
  tracking.marker_ids = {50};
  EXPECT_NE(message(sim, tracking).find("marker id 50 is not in DICT_4X4_50"), std::string::npos);
  tracking = {};
  sim.frames_per_step = 0;
  EXPECT_NE(message(sim, tracking).find("frames_per_step"), std::string::npos);
}

// Supersampling every pixel would make the simulator too slow for the 30 fps frame
// loop; only pixels on an edge need it. Counted, not timed: tests never depend on
// timing (its speed is in `make bench`, BM_SimCapture640x480).
TEST(SimSource, OnlyEdgePixelsAreSupersampled) {
  config::CameraConfig cam;
  config::SimConfig sim;
  sim.distortion = {-0.2, 0.05, 0.001, 0.001, 0.0};  // the Newton-refined path
  SimSource src(cam, sim, config::TrackingConfig{});
  ASSERT_TRUE(src.next());
  EXPECT_GT(src.scene().supersampled_pixels(), 0);
  EXPECT_LT(src.scene().supersampled_pixels(), 640 * 480 / 20);
}

}  // namespace
}  // namespace ostd::capture
