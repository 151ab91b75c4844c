// The simulated camera is the ground truth every tracking and calibration test leans on,
// so these tests check it against OpenCV itself: ArUco must find the marker, and the
// corners it finds must sit where cv::projectPoints puts the truth pose's corners.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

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
  px.reserve(xd.size());
  for (const auto& p : xd) px.emplace_back(k[0] * p.x + k[1] * p.y + k[2], k[3] * p.y + k[4]);
  return px;
}

// Detects every marker of the frame: id → its four corners.
std::map<int, std::vector<cv::Point2f>> detect_all(const cv::Mat& gray,
                                                   const std::string& dictionary) {
  const auto dict = cv::aruco::getPredefinedDictionary(aruco_dictionary_id(dictionary));
  auto params = cv::aruco::DetectorParameters::create();
  params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
  // The default stops refining at 0.1 px steps, coarser than what is measured here.
  params->cornerRefinementMinAccuracy = 0.001;
  params->cornerRefinementMaxIterations = 100;
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  cv::aruco::detectMarkers(gray, dict, corners, ids, params);
  std::map<int, std::vector<cv::Point2f>> found;
  for (size_t i = 0; i < ids.size(); ++i) found[ids[i]] = corners[i];
  return found;
}

// Detects marker `id` and returns its four corners, or an empty vector.
std::vector<cv::Point2f> detect(const cv::Mat& gray, const std::string& dictionary, int id) {
  const std::map<int, std::vector<cv::Point2f>> found = detect_all(gray, dictionary);
  const auto it = found.find(id);
  return it == found.end() ? std::vector<cv::Point2f>{} : it->second;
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
  auto message = [&](const config::SimConfig& sim, const config::TrackingConfig& tracking) {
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

// --- Marker layouts: several markers fixed in the case frame's plane ---------------------

namespace layouts {

// A layout marker at (x, y) in the case plane, turned about z by `quarter_turns` × 90°.
// cos and sin are computed, not written out, as a case file's numbers would be: the
// scene must accept rotations that are a multiple of 90° up to rounding.
config::LayoutMarker marker(int id, double size_mm, double x, double y, int quarter_turns) {
  const double a = quarter_turns * std::numbers::pi / 2;
  config::LayoutMarker m;
  m.id = id;
  m.size_mm = size_mm;
  m.T_case_marker = {
      std::cos(a), -std::sin(a), 0, x, std::sin(a), std::cos(a), 0, y, 0, 0, 1, 0, 0, 0, 0, 1};
  return m;
}

Eigen::Matrix4d T_case_marker(const config::LayoutMarker& m) {
  Eigen::Matrix4d T;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) T(r, c) = m.T_case_marker[4 * r + c];
  }
  return T;
}

// Four markers of DICT_4X4_50 around the case origin: other ids, sizes and turns than
// the default marker, offsets of about ±45 mm, quiet zones clear of one another.
std::vector<config::LayoutMarker> four() {
  return {marker(3, 40, -45, 25, 0), marker(7, 30, 45, 25, 1), marker(12, 35, -45, -45, 2),
          marker(20, 25, 40, -40, 3)};
}

// Runs the source's whole path; every marker of the layout must be found in every frame
// (and nothing else), each corner where the truth T_cam_case · T_case_marker projects
// it. Returns the largest corner error (px).
double worst_layout_corner_error(SimSource& src, const config::SimConfig& sim,
                                 const std::vector<config::LayoutMarker>& layout,
                                 const std::string& dictionary, int* frames_out) {
  double worst = 0;
  int frames = 0;
  while (auto f = src.next()) {
    ++frames;
    const auto found = detect_all(f->gray, dictionary);
    EXPECT_EQ(found.size(), layout.size()) << "frame " << f->sequence;
    for (const config::LayoutMarker& m : layout) {
      const auto it = found.find(m.id);
      if (it == found.end()) {
        ADD_FAILURE() << "marker id " << m.id << " not found in frame " << f->sequence;
        continue;
      }
      const auto truth = truth_corners(*f->T_cam_marker_truth * T_case_marker(m), sim, m.size_mm);
      for (int c = 0; c < 4; ++c) {
        const cv::Point2f& p = it->second[c];
        const double e = std::hypot(p.x - truth[c].x, p.y - truth[c].y);
        EXPECT_LT(e, 2.0) << "frame " << f->sequence << " id " << m.id << " corner " << c;
        worst = std::max(worst, e);
      }
    }
  }
  *frames_out = frames;
  return worst;
}

}  // namespace layouts

TEST(SimLayout, EveryMarkerIsFoundAtItsProjectedCornersAlongTheTablePath) {
  config::CameraConfig cam;
  config::SimConfig sim = sharp();
  sim.frames_per_step = 1;
  const config::TrackingConfig tracking;
  const auto layout = layouts::four();
  SimSource src(cam, sim, tracking, layout);
  int frames = 0;
  const double worst =
      layouts::worst_layout_corner_error(src, sim, layout, tracking.dictionary, &frames);
  EXPECT_EQ(frames, 4 * sim.steps + 1);
  // The one-marker scene's bound (SharpFrameCornersMatch...): the corners are as exact.
  EXPECT_LT(worst, 0.3);
  std::printf("4-marker layout, sharp: worst corner error %.3f px over %d frames\n", worst, frames);
}

// Under distortion and a tilt, cornerSubPix's own pull on small, slanted squares (see
// DistortedTiltedFrameCornersMatch...) is larger than the 0.3 px bound above, so the
// layout is held to what the one-marker scene renders: each marker of the layout must
// look, and be detected, as that marker alone at T_cam_case · T_case_marker.
TEST(SimLayout, EachMarkerLooksAsItWouldAloneDistortedAndTilted) {
  config::SimConfig sim = sharp();
  sim.distortion = {-0.28, 0.09, 0.0012, -0.0009, 0.0};
  sim.tilt_deg = {8.0, -10.0, 25.0};  // the turn about z slants every edge
  sim.center_mm = {-40.0, -30.0};
  const config::TrackingConfig tracking;
  const auto layout = layouts::four();
  SimScene scene(640, 480, sim, tracking, layout);
  const Eigen::Matrix4d T_cam_case = sim_marker_pose(sim, 0);
  cv::Mat radiance, gray;
  scene.render(T_cam_case, radiance);
  radiance.convertTo(gray, CV_8U);
  const auto found = detect_all(gray, tracking.dictionary);
  EXPECT_EQ(found.size(), layout.size());

  const int cells = 4 + 2;  // DICT_4X4_50 with its black border
  double worst_truth = 0, worst_alone = 0, worst_grey = 0;
  for (const config::LayoutMarker& m : layout) {
    const Eigen::Matrix4d T = T_cam_case * layouts::T_case_marker(m);
    config::TrackingConfig alone_tracking;
    alone_tracking.marker_ids = {m.id};
    alone_tracking.marker_size_mm = m.size_mm;
    SimScene alone(640, 480, sim, alone_tracking);
    cv::Mat alone_radiance, alone_gray;
    alone.render(T, alone_radiance);
    alone_radiance.convertTo(alone_gray, CV_8U);

    // Grey levels over the marker and the inner half of its quiet zone, a polygon of
    // projected points along the square's sides (the lens bows them).
    const double r = m.size_mm / 2 + m.size_mm / cells;
    std::vector<cv::Point> outline;
    for (int side = 0; side < 4; ++side) {
      for (int k = 0; k < 16; ++k) {
        const double t = -r + 2 * r * k / 16;
        const Eigen::Vector2d p[4] = {{t, r}, {r, -t}, {-t, -r}, {-r, t}};
        const Eigen::Vector2d px = scene.camera().project(
            T.block<3, 3>(0, 0) * Eigen::Vector3d(p[side].x(), p[side].y(), 0) +
            T.block<3, 1>(0, 3));
        outline.emplace_back(static_cast<int>(std::lround(px.x())),
                             static_cast<int>(std::lround(px.y())));
      }
    }
    cv::Mat mask(480, 640, CV_8U, cv::Scalar(0));
    cv::fillPoly(mask, std::vector<std::vector<cv::Point>>{outline}, cv::Scalar(255));
    cv::Mat diff;
    cv::absdiff(radiance, alone_radiance, diff);
    double max_diff = 0;
    cv::minMaxLoc(diff, nullptr, &max_diff, nullptr, nullptr, mask);
    worst_grey = std::max(worst_grey, max_diff);
    EXPECT_GT(cv::countNonZero(mask), 500) << "id " << m.id;

    const auto it = found.find(m.id);
    const auto single = detect_all(alone_gray, tracking.dictionary);
    ASSERT_NE(it, found.end()) << "marker id " << m.id << " not found";
    ASSERT_EQ(single.count(m.id), 1u) << "marker id " << m.id << " not found alone";
    const auto truth = truth_corners(T, sim, m.size_mm);
    for (int c = 0; c < 4; ++c) {
      const cv::Point2f p = it->second[c], q = single.at(m.id)[c];
      worst_truth = std::max(worst_truth, std::hypot(p.x - truth[c].x, p.y - truth[c].y));
      worst_alone = std::max(worst_alone, std::hypot(double{p.x} - q.x, double{p.y} - q.y));
    }
  }
  std::printf(
      "4-marker layout, distorted and tilted: corners %.3f px from the truth, %.4f px from "
      "each marker alone; grey levels within %.2g of it\n",
      worst_truth, worst_alone, worst_grey);
  // Same geometry computed in another frame: equal up to rounding, far below a grey level.
  EXPECT_LT(worst_grey, 0.01);
  EXPECT_LT(worst_alone, 0.01);
  EXPECT_LT(worst_truth, 0.5);
}

TEST(SimLayout, PoseMovesTheCaseFrameAndDescribeCountsTheMarkers) {
  config::CameraConfig cam;
  cam.width = 160;
  cam.height = 120;
  config::SimConfig sim;
  sim.steps = 1;
  sim.frames_per_step = 1;
  SimSource src(cam, sim, config::TrackingConfig{}, layouts::four());
  EXPECT_NE(src.describe().find("DICT_4X4_50, layout of 4 markers (ids 3 7 12 20) at 400 mm"),
            std::string::npos)
      << src.describe();
  // The table carries the whole plate: the truth is the case frame's pose, as without a
  // layout it is the marker's.
  for (int i = 0; i < 3; ++i) {
    const auto f = src.next();
    ASSERT_TRUE(f);
    EXPECT_TRUE(f->T_cam_marker_truth->isApprox(sim_marker_pose(sim, xy_table_sweep(1)[i])));
  }
  auto opened = open_source("sim:", cam, sim, config::TrackingConfig{}, layouts::four());
  EXPECT_EQ(opened->describe(), src.describe());
}

// Without a layout the scene is the one marker it always was, frame for frame. (Checked
// also against the renderer before layouts existed, on 240 poses, when they came in.)
TEST(SimLayout, EmptyLayoutRendersTheOneMarkerSceneBitForBit) {
  config::SimConfig sim = sharp();
  sim.distortion = {-0.28, 0.09, 0.0012, -0.0009, 0.0};
  config::TrackingConfig tracking;
  tracking.marker_ids = {5, 9};
  tracking.marker_size_mm = 45;
  SimScene old_way(640, 480, sim, tracking);
  SimScene empty(640, 480, sim, tracking, {});
  // The same marker as a layout of one at the case origin.
  SimScene one(640, 480, sim, tracking, {layouts::marker(5, 45, 0, 0, 0)});
  cv::Mat a, b, c;
  for (int step = -4; step <= 4; step += 2) {
    config::SimConfig posed = sim;
    posed.tilt_deg = {10.0 * step, -3.0 * step, 7.0 * step};
    const Eigen::Matrix4d T = sim_marker_pose(posed, step);
    old_way.render(T, a);
    empty.render(T, b);
    one.render(T, c);
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0) << "step " << step;
    EXPECT_EQ(cv::norm(a, c, cv::NORM_INF), 0.0) << "step " << step;
    EXPECT_EQ(old_way.supersampled_pixels(), empty.supersampled_pixels());
  }
  config::CameraConfig cam;
  config::SimConfig noisy;  // default noise and blur
  SimSource src_old(cam, noisy, tracking), src_empty(cam, noisy, tracking, {});
  EXPECT_EQ(src_old.describe(), src_empty.describe());
  for (int i = 0; i < 3; ++i) {
    const auto fa = src_old.next(), fb = src_empty.next();
    ASSERT_TRUE(fa && fb);
    EXPECT_EQ(cv::norm(fa->gray, fb->gray, cv::NORM_INF), 0.0) << "frame " << i;
    EXPECT_EQ(*fa->T_cam_marker_truth, *fb->T_cam_marker_truth);
  }
}

TEST(SimLayout, LayoutsItCannotRenderAreRefusedNamingTheMarker) {
  const auto message = [](const std::vector<config::LayoutMarker>& layout) {
    try {
      SimScene scene(64, 48, sharp(), config::TrackingConfig{}, layout);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const auto expect_in = [](const std::string& msg, const std::string& part) {
    EXPECT_NE(msg.find(part), std::string::npos) << "\"" << part << "\" not in: " << msg;
  };
  using layouts::marker;
  auto layout = layouts::four();

  auto raised = layout;
  raised[1].T_case_marker[11] = 5.0;  // z = 5 mm
  expect_in(message(raised), "layout marker 1 (id 7) is not in the case frame's plane z = 0");
  expect_in(message(raised), "its centre at z = 5 mm");

  auto tilted = layout;  // turned 10° about x: its z axis leaves the case's
  const double c = std::cos(10 * std::numbers::pi / 180), s = std::sin(10 * std::numbers::pi / 180);
  tilted[2].T_case_marker = {-1, 0, 0, -45, 0, -c, -s, -45, 0, -s, c, 0, 0, 0, 0, 1};
  expect_in(message(tilted), "layout marker 2 (id 12) is not in the case frame's plane z = 0");
  expect_in(message(tilted), "expected every marker's z axis along the case's +z");

  auto turned = layout;
  turned[3] = marker(20, 25, 40, -40, 0);
  const double h = std::sqrt(0.5);
  turned[3].T_case_marker = {h, -h, 0, 40, h, h, 0, -40, 0, 0, 1, 0, 0, 0, 0, 1};
  expect_in(message(turned), "layout marker 3 (id 20) is turned 45° about z");
  expect_in(message(turned), "multiple of 90°");

  auto scaled = layout;
  scaled[0].T_case_marker[0] = 2.0;
  expect_in(message(scaled), "layout marker 0 (id 3): the rotation part of T_case_marker");

  // A 30 mm marker's white square is 50 mm across (two 5 mm cells of quiet zone each side).
  expect_in(message({marker(3, 30, 0, 0, 0), marker(7, 30, 49, 10, 0)}),
            "the white square of layout marker 1 (id 7) overlaps that of layout marker 0 (id 3)");
  EXPECT_EQ(message({marker(3, 30, 0, 0, 0), marker(7, 30, 50, 10, 1)}), "no error")
      << "squares that only touch are a board, and fine";

  auto unknown = layout;
  unknown[1].id = 50;
  expect_in(message(unknown), "layout marker 1 (id 50) is not in DICT_4X4_50 (ids 0..49)");

  auto repeated = layout;
  repeated[2].id = 3;
  expect_in(message(repeated), "layout marker 2 (id 3) repeats the id of layout marker 0 (id 3)");

  auto flat = layout;
  flat[0].size_mm = 0;
  expect_in(message(flat), "layout marker 0 (id 3): size_mm 0 must be positive");

  // The frame source passes the scene's word on.
  try {
    SimSource src(config::CameraConfig{}, config::SimConfig{}, config::TrackingConfig{}, unknown);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    expect_in(e.what(), "layout marker 1 (id 50)");
  }
}

// Exact rendering, checked against an independent area computation: facing the camera
// at 500 mm with f = 500 px, a case-plane millimetre is a pixel, and every piece is an
// axis-aligned rectangle, so each pixel's true value is a sum of rectangle overlaps.
TEST(SimLayout, FrontoParallelLayoutMatchesTheAreaWeightedTruth) {
  config::SimConfig sim = sharp();
  sim.intrinsics = {500.0, 0.0, 320.0, 500.0, 240.0};
  const config::TrackingConfig tracking;
  const auto layout = layouts::four();
  SimScene scene(640, 480, sim, tracking, layout);
  // Shifted off the pixel grid by fractions, so that edges cut pixels anywhere.
  const double tu = 0.3, tv = 0.17;
  Eigen::Matrix4d T = sim_marker_pose(sim, 0);
  T.block<3, 1>(0, 3) = Eigen::Vector3d(tu, tv, 500);
  cv::Mat radiance;
  scene.render(T, radiance);

  // Case point (X, Y) is at pixel (X + 320 + tu, 240 + tv - Y). Painter's sums: the
  // background everywhere, then each nested rectangle adds its grey minus the one below.
  cv::Mat truth(480, 640, CV_64F, cv::Scalar(SimScene::kBackground));
  cv::Mat partial(480, 640, CV_8U, cv::Scalar(0));  // an edge runs through the pixel
  const auto add_rect = [&](double x0, double x1, double y0, double y1, double delta) {
    const double u0 = x0 + 320 + tu, u1 = x1 + 320 + tu;
    const double v0 = 240 + tv - y1, v1 = 240 + tv - y0;
    for (int v = std::max(0, static_cast<int>(std::floor(v0 + 0.5)));
         v <= std::min(479, static_cast<int>(std::floor(v1 + 0.5))); ++v) {
      for (int u = std::max(0, static_cast<int>(std::floor(u0 + 0.5)));
           u <= std::min(639, static_cast<int>(std::floor(u1 + 0.5))); ++u) {
        const double a = std::max(0.0, std::min(u1, u + 0.5) - std::max(u0, u - 0.5)) *
                         std::max(0.0, std::min(v1, v + 0.5) - std::max(v0, v - 0.5));
        truth.at<double>(v, u) += delta * a;
        if (a > 0 && a < 1) partial.at<uint8_t>(v, u) = 1;
      }
    }
  };
  // sim_scene.cpp's geometry: a marker's own plate is 1.5 × 1.1 of its side each way from
  // its centre, the scene's plate their bounding box; the quiet zone is two cells.
  double px0 = 1e9, px1 = -1e9, py0 = 1e9, py1 = -1e9;
  for (const auto& m : layout) {
    const double x = m.T_case_marker[3], y = m.T_case_marker[7];
    px0 = std::min(px0, x - 1.5 * m.size_mm);
    px1 = std::max(px1, x + 1.5 * m.size_mm);
    py0 = std::min(py0, y - 1.1 * m.size_mm);
    py1 = std::max(py1, y + 1.1 * m.size_mm);
  }
  add_rect(px0, px1, py0, py1, SimScene::kPlate - SimScene::kBackground);
  const auto dict = cv::aruco::getPredefinedDictionary(aruco_dictionary_id(tracking.dictionary));
  const int n = dict->markerSize + 2;
  for (const auto& m : layout) {
    const double cell = m.size_mm / n, h = m.size_mm / 2, w = h + 2 * cell;
    const double x = m.T_case_marker[3], y = m.T_case_marker[7];
    add_rect(x - w, x + w, y - w, y + w, SimScene::kWhite - SimScene::kPlate);
    cv::Mat bits;
    cv::aruco::drawMarker(dict, m.id, n, bits, 1);
    const Eigen::Matrix4d Tm = layouts::T_case_marker(m);
    for (int row = 0; row < n; ++row) {
      for (int col = 0; col < n; ++col) {
        if (bits.at<uint8_t>(row, col) > 127) continue;
        // The cell's corners in marker coordinates (y up, row 0 at the top), then in the
        // case plane, where it is again an axis-aligned rectangle.
        const Eigen::Vector4d a = Tm * Eigen::Vector4d(-h + col * cell, h - row * cell, 0, 1);
        const Eigen::Vector4d b =
            Tm * Eigen::Vector4d(-h + (col + 1) * cell, h - (row + 1) * cell, 0, 1);
        add_rect(std::min(a.x(), b.x()), std::max(a.x(), b.x()), std::min(a.y(), b.y()),
                 std::max(a.y(), b.y()), SimScene::kBlack - SimScene::kWhite);
      }
    }
  }

  const double full = 255.0;  // exposure 1
  double worst_inner = 0, worst_edge = 0, sum_diff = 0;
  int edge_pixels = 0, mixed = 0;
  for (int v = 0; v < 480; ++v) {
    for (int u = 0; u < 640; ++u) {
      const double want = full * truth.at<double>(v, u);
      const double diff = radiance.at<float>(v, u) - want;
      sum_diff += diff;
      if (partial.at<uint8_t>(v, u) == 0) {
        worst_inner = std::max(worst_inner, std::abs(diff));
        continue;
      }
      ++edge_pixels;
      worst_edge = std::max(worst_edge, std::abs(diff));
      bool pure = false;
      for (double g :
           {SimScene::kBackground, SimScene::kPlate, SimScene::kWhite, SimScene::kBlack}) {
        pure = pure || std::abs(want - full * g) < 1e-6;
      }
      if (!pure) ++mixed;  // the pixel sees two grey levels: it must be supersampled
    }
  }
  std::printf(
      "fronto-parallel layout: %d edge pixels, %d of two greys, %d supersampled; worst error "
      "%.2g inside pieces, %.3f on edges; mean error %.2g grey levels\n",
      edge_pixels, mixed, scene.supersampled_pixels(), worst_inner, worst_edge,
      sum_diff / (640.0 * 480.0));
  // Inside one piece a pixel is that piece's grey (float rounding only).
  EXPECT_LT(worst_inner, 1e-3);
  // Across an edge, the lattice's coverage error is at most 1/(2N) of the contrast for one
  // axis-aligned edge, more where two edges meet; a wrong piece would be off by tens.
  EXPECT_LT(worst_edge, 0.87 * 255 * 2.0 / SimScene::kSubsamples);
  // Signed errors along an edge cancel: the picture's mean grey is the truth's.
  EXPECT_LT(std::abs(sum_diff / (640.0 * 480.0)), 1e-3);
  // Every pixel of two greys is supersampled, and few others: those on a boundary between
  // two rectangles of one marker colour that do not make up a rectangle together. Not
  // the lines that cut the plate into rectangles, the background and the quiet zones
  // into their rings' pieces, nor those between cells of one colour: all one grey.
  EXPECT_GE(scene.supersampled_pixels(), mixed);
  EXPECT_LT(scene.supersampled_pixels(), mixed * 115 / 100);
}

}  // namespace
}  // namespace ostd::capture
