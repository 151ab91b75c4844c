// The pivot calibration on poses made here with Eigen alone (no tracker, no simulator):
// a tip at a known point of the tool frame held in a known divot while the handpiece
// swings round cones, exact and with the noise of a tracked pose; too narrow a swing, a
// slipping tip and too few frames refused with a reason.
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "daemon/model/pivot_solver.hpp"
#include "daemon/model/transform.hpp"

namespace ostd::model {
namespace {

using ::testing::HasSubstr;

constexpr double kDeg = std::numbers::pi / 180.0;

const Eigen::Vector3d kTip(3.0, -40.0, -95.0);     // tool frame
const Eigen::Vector3d kDivot(35.0, -55.0, 410.0);  // camera frame

// The handpiece with its axis (tool −z) round a cone of `cone_deg` about the camera's +z
// at azimuth phi, turned `twist_deg` about its own axis; the tip at the divot.
Eigen::Matrix4d swung(double cone_deg, double phi, double twist_deg) {
  const Eigen::Matrix3d facing = Eigen::Vector3d(1, -1, -1).asDiagonal();  // tool z to −cam z
  const Eigen::Vector3d tilt_axis(std::cos(phi), std::sin(phi), 0);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(cone_deg * kDeg, tilt_axis).toRotationMatrix() *
                            facing * Eigen::AngleAxisd(twist_deg * kDeg, Eigen::Vector3d::UnitZ());
  return make_rigid(R, kDivot - R * kTip);
}

std::vector<Eigen::Matrix4d> cone_sweep(int n, double cone_deg) {
  std::vector<Eigen::Matrix4d> poses;
  for (int i = 0; i < n; ++i) {
    const double phi = 4 * std::numbers::pi * i / n;
    poses.push_back(swung(i < n / 2 ? cone_deg : cone_deg / 2, phi, 10 * std::sin(phi)));
  }
  return poses;
}

// A tracked pose's error: rotation noise about a random axis, translation noise.
std::vector<Eigen::Matrix4d> with_noise(std::vector<Eigen::Matrix4d> poses, double rot_deg,
                                        double trans_mm, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 1);
  for (Eigen::Matrix4d& T : poses) {
    const Eigen::Vector3d w(g(rng), g(rng), g(rng));
    const Eigen::Matrix3d dR =
        Eigen::AngleAxisd(rot_deg * kDeg * w.norm() / std::sqrt(3.0), w.normalized())
            .toRotationMatrix();
    T.topLeftCorner<3, 3>() = dR * T.topLeftCorner<3, 3>();
    T.topRightCorner<3, 1>() += trans_mm * Eigen::Vector3d(g(rng), g(rng), g(rng));
  }
  return poses;
}

TEST(PivotSolver, RecoversTheTipExactlyFromExactPoses) {
  const std::vector<Eigen::Matrix4d> poses = cone_sweep(120, 20);
  const PivotResult r = solve_pivot(poses, {});
  ASSERT_TRUE(r.ok()) << r.problem;
  EXPECT_LT((r.tip_tool - kTip).norm(), 1e-9);
  EXPECT_LT((r.pivot_ref - kDivot).norm(), 1e-9);
  EXPECT_LT(r.rms_mm, 1e-9);
  EXPECT_EQ(r.frames, 120);
  // Two cones of 20° and 10° with a twist of ±10°: the orientations span 40° across both
  // of the cone's axes (a little more where the twist adds to the tilt).
  EXPECT_GT(r.rotation_span_deg, 38);
  EXPECT_LT(r.widest_span_deg, 50);
}

// Tracked poses at 400 mm: about 0.3 mm and 0.3° of noise per frame (README "Tracking").
// The tip, 100 mm from the markers, then scatters by ~0.6 mm per frame; 200 frames over
// cones of 20° bring the fit within 0.3 mm of the truth, and its RMS reports the scatter.
TEST(PivotSolver, RecoversTheTipWithinItsBoundFromNoisyPoses) {
  for (unsigned seed : {1u, 2u, 3u}) {
    const std::vector<Eigen::Matrix4d> poses = with_noise(cone_sweep(200, 20), 0.3, 0.3, seed);
    const PivotResult r = solve_pivot(poses, {});
    ASSERT_TRUE(r.ok()) << r.problem;
    EXPECT_LT((r.tip_tool - kTip).norm(), 0.3) << "seed " << seed;
    EXPECT_LT((r.pivot_ref - kDivot).norm(), 0.3) << "seed " << seed;
    EXPECT_GT(r.rms_mm, 0.2);
    EXPECT_LT(r.rms_mm, 1.0);
  }
}

TEST(PivotSolver, RefusesASwingAboutOneAxisOnly) {
  // Turned about the drilling axis alone (and a little across): the tip is unknown along it.
  std::vector<Eigen::Matrix4d> poses;
  poses.reserve(60);
  for (int i = 0; i < 60; ++i) poses.push_back(swung(1.0 * (i % 2), 0, -40 + 80.0 * i / 59));
  const PivotResult r = solve_pivot(poses, {});
  EXPECT_FALSE(r.ok());
  EXPECT_THAT(r.problem, HasSubstr("about any axis across it"));
  EXPECT_THAT(r.problem, HasSubstr("swing it in two directions"));
  EXPECT_NEAR(r.widest_span_deg, 80, 1);
  EXPECT_LT(r.rotation_span_deg, 2);
}

TEST(PivotSolver, RefusesANarrowSwingByTheConfiguredLimit) {
  const std::vector<Eigen::Matrix4d> poses = cone_sweep(100, 5);  // spans 10°
  PivotOptions options;
  EXPECT_THAT(solve_pivot(poses, options).problem, HasSubstr("(at least 15.00° needed)"));
  options.min_rotation_deg = 8;
  EXPECT_TRUE(solve_pivot(poses, options).ok());
}

TEST(PivotSolver, RefusesATipThatSlipped) {
  std::vector<Eigen::Matrix4d> poses = cone_sweep(100, 20);
  // The tip wanders 3 mm in the second half.
  for (std::size_t i = 50; i < poses.size(); ++i) poses[i](0, 3) += 3.0;
  const PivotResult r = solve_pivot(poses, {});
  EXPECT_FALSE(r.ok());
  EXPECT_THAT(r.problem, HasSubstr("above the limit of 1.00 mm"));
  EXPECT_THAT(r.problem, HasSubstr("slipped"));
  EXPECT_GT(r.rms_mm, 1.0);
}

TEST(PivotSolver, RefusesTooFewFrames) {
  const std::vector<Eigen::Matrix4d> poses = cone_sweep(10, 20);
  const PivotResult r = solve_pivot(poses, {});
  EXPECT_THAT(r.problem, HasSubstr("10 frames with the tool tracked"));
  EXPECT_THAT(r.problem, HasSubstr("at least 20"));
}

}  // namespace
}  // namespace ostd::model
