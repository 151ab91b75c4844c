// The per-frame pose check and the motion model, each on its own.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>

#include "daemon/bench/independent_experiment.hpp"
#include "daemon/bench/warped_marker_frames.hpp"
#include "daemon/tracking/edge_refinement.hpp"
#include "daemon/tracking/motion_model.hpp"
#include "daemon/tracking/pose_check.hpp"

namespace ostd::tracking {
namespace {

constexpr double kSide = 50.0;

std::array<cv::Point3d, 4> square(double side) {
  const double h = side / 2;
  return {cv::Point3d(-h, h, 0), cv::Point3d(h, h, 0), cv::Point3d(h, -h, 0),
          cv::Point3d(-h, -h, 0)};
}

// One frame of the independent generator with its true pose, the outline measured around
// the true corners, and a checker holding it.
struct MeasuredFrame {
  bench::WarpedCamera camera = bench::paper_camera(640, 480);
  Eigen::Matrix4d truth;
  EdgeMeasurement edges;
  std::array<cv::Point2f, 4> corners{};  // refined, pixels
  PoseChecker checker{camera.intrinsics, PoseCheckOptions{}, 1};

  explicit MeasuredFrame(uint64_t seed) {
    bench::WarpedMarkerRenderer renderer(camera, bench::PrintedMarker{});
    const std::vector<cv::Mat> backgrounds = bench::load_backgrounds(
        bench::opencv_sample_images(), camera.width, camera.height, {"building.jpg"});
    std::mt19937_64 rng(seed);
    truth = bench::random_marker_pose(rng, renderer, bench::PoseRange{});
    cv::Mat gray;
    renderer.render(truth, backgrounds[0], bench::WarpedImaging{}, seed, gray);
    const std::array<cv::Point3d, 4> object = square(kSide);
    for (std::size_t i = 0; i < 4; ++i) {
      const cv::Point3d& p = object[i];
      const Eigen::Vector2d uv = renderer.project(truth, Eigen::Vector3d(p.x, p.y, p.z));
      // A detector's coarse corners: a pixel or so off.
      corners[i] = cv::Point2f(static_cast<float>(std::round(uv.x())),
                               static_cast<float>(std::round(uv.y())));
    }
    EdgeRefiner refiner(PixelLens(camera.intrinsics, camera.distortion), 6, 1.5);
    EXPECT_TRUE(refiner.refine(gray, corners, edges));
    checker.add(edges, square(kSide));
    checker.prepare();
  }

  // IPPE's best pose from four corners, the way the tracker solves it.
  Eigen::Matrix4d solve(const std::array<cv::Point2f, 4>& c) const {
    const std::array<cv::Point3d, 4> object = square(kSide);
    const std::vector<cv::Point3d> obj(object.begin(), object.end());
    const std::vector<cv::Point2f> img(c.begin(), c.end());
    const cv::Matx33d K(camera.intrinsics.fx, camera.intrinsics.skew, camera.intrinsics.cx, 0,
                        camera.intrinsics.fy, camera.intrinsics.cy, 0, 0, 1);
    cv::Vec3d rvec, tvec;
    cv::solvePnP(obj, img, K, cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_IPPE_SQUARE);
    cv::Matx33d R;
    cv::Rodrigues(rvec, R);
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    for (int r = 0; r < 3; ++r) {
      for (int k = 0; k < 3; ++k) T(r, k) = R(r, k);
      T(r, 3) = tvec[r];
    }
    return T;
  }
};

TEST(PoseCheck, TheTruePoseAndThePoseOfTheRefinedCornersPass) {
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    const MeasuredFrame f(seed);
    const PoseFit truth = f.checker.fit(f.truth);
    const PoseFit solved = f.checker.fit(f.solve(f.corners));
    EXPECT_EQ(truth.dof, 2);
    EXPECT_TRUE(truth.passed()) << "seed " << seed << ": chi2 " << truth.chi2;
    EXPECT_TRUE(solved.passed()) << "seed " << seed << ": chi2 " << solved.chi2;
    EXPECT_GT(truth.edge_noise_px, 0.0);
  }
}

// The failure this check is for: one corner left where the detector put it, 2.5 px off.
// The pose of the four corners hides most of it (its RMS is a fraction of a pixel), but
// it does not explain the measured outline.
TEST(PoseCheck, APoseFromACornerLeftUnrefinedFails) {
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    const MeasuredFrame f(seed);
    std::array<cv::Point2f, 4> bad = f.corners;
    bad[0] += cv::Point2f(1.8f, -1.7f);
    const Eigen::Matrix4d T = f.solve(bad);
    const PoseFit fit = f.checker.fit(T);
    EXPECT_FALSE(fit.passed()) << "seed " << seed << ": chi2 " << fit.chi2 << " threshold "
                               << fit.threshold;
  }
}

TEST(PoseCheck, APoseAMillimetreOffFails) {
  const MeasuredFrame f(3);
  Eigen::Matrix4d T = f.truth;
  T(0, 3) += 1.0;
  EXPECT_FALSE(f.checker.fit(T).passed());
  T = f.truth;
  T(2, 3) += 4.0;  // 1 % further: the square is 1 % smaller
  EXPECT_FALSE(f.checker.fit(T).passed());
}

TEST(PoseCheck, APoseBehindTheCameraFails) {
  const MeasuredFrame f(2);
  Eigen::Matrix4d T = f.truth;
  T.topRightCorner<3, 1>() *= -1.0;
  const PoseFit fit = f.checker.fit(T);
  EXPECT_FALSE(fit.passed());
  EXPECT_TRUE(std::isinf(fit.chi2));
}

TEST(PoseCheck, NothingMeasuredNothingPasses) {
  PoseChecker checker(bench::paper_camera(640, 480).intrinsics, PoseCheckOptions{}, 1);
  checker.add(EdgeMeasurement{}, square(kSide));  // not valid: not added
  checker.prepare();
  EXPECT_EQ(checker.size(), 0u);
  EXPECT_FALSE(checker.fit(Eigen::Matrix4d::Identity()).passed());
}

TEST(PoseCheck, ChiSquareQuantilesAreCloseToTheTables) {
  // Exact values: 2 dof at 1e-4 is 18.42; 10 dof at 1e-3 is 29.59; 26 dof at 1e-4 is 61.66.
  EXPECT_NEAR(chi_square_quantile(2, 1e-4), 18.42, 1.0);
  EXPECT_NEAR(chi_square_quantile(10, 1e-3), 29.59, 0.6);
  EXPECT_NEAR(chi_square_quantile(26, 1e-4), 61.66, 1.0);
}

Eigen::Matrix4d pose_at(double x, double z, double turn_deg) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() =
      Eigen::AngleAxisd(turn_deg * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix() *
      Eigen::Vector3d(1, -1, -1).asDiagonal();
  T(0, 3) = x;
  T(2, 3) = z;
  return T;
}

ImageFootprint footprint(double u, double side) {
  ImageFootprint f;
  f.centre = Eigen::Vector2d(u, 240);
  f.side_px = side;
  f.marker = 0;
  return f;
}

TEST(MotionModel, ASmallMoveContinuesAJumpDoesNot) {
  MotionModel m(MotionLimits{}, 520);
  EXPECT_FALSE(m.pose_continues(pose_at(0, 400, 0), 0)) << "no previous frame";
  m.accept(pose_at(0, 400, 0), footprint(320, 65), 1'000'000);
  const int64_t next = 1'033'333;
  EXPECT_TRUE(m.pose_continues(pose_at(3, 401, 1), next));
  EXPECT_TRUE(m.image_continues(footprint(324, 65.5), next));
  // 80 mm in one frame, or a 20° turn: no head does that.
  EXPECT_FALSE(m.pose_continues(pose_at(80, 400, 0), next));
  EXPECT_FALSE(m.pose_continues(pose_at(0, 400, 20), next));
  // The image: a third of the frame across, or twice the size.
  EXPECT_FALSE(m.image_continues(footprint(520, 65), next));
  EXPECT_FALSE(m.image_continues(footprint(320, 130), next));
  // Another marker of the layout carries the pose: its footprint is not comparable.
  ImageFootprint other = footprint(520, 30);
  other.marker = 1;
  EXPECT_TRUE(m.image_continues(other, next));
}

TEST(MotionModel, TimeDecides) {
  MotionModel m(MotionLimits{}, 520);
  m.accept(pose_at(0, 400, 0), footprint(320, 65), 1'000'000);
  // The same pose, but after the longest gap the past is still evidence across.
  const auto gap_us = static_cast<int64_t>(MotionLimits{}.max_gap_ms * 1000);
  EXPECT_TRUE(m.pose_continues(pose_at(0, 400, 0), 1'000'000 + gap_us));
  EXPECT_FALSE(m.pose_continues(pose_at(0, 400, 0), 1'000'000 + gap_us + 1));
  EXPECT_FALSE(m.pose_continues(pose_at(0, 400, 0), 1'000'000)) << "the same instant";
  EXPECT_FALSE(m.pose_continues(pose_at(0, 400, 0), 900'000)) << "time going backwards";
  // The longer the time, the further the head may have gone.
  EXPECT_FALSE(m.pose_continues(pose_at(30, 400, 0), 1'010'000));
  EXPECT_TRUE(m.pose_continues(pose_at(30, 400, 0), 1'100'000));
  m.reset();
  EXPECT_FALSE(m.pose_continues(pose_at(0, 400, 0), 1'033'333));
}

}  // namespace
}  // namespace ostd::tracking
