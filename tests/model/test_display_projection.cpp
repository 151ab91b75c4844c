// Eq. 9–11: marker → eye, the depth replaced by t_1z × scale, and K_c M' to display pixels,
// checked on the paper's Table 1 device.
#include <cmath>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "daemon/model/calibration.hpp"
#include "daemon/model/display_projection.hpp"
#include "daemon/model/transform.hpp"

namespace ostd::model {
namespace {

// Display pixels of a few hundred from ~20 double operations: rounding ~1e-13 px; 1e-9 px
// still fails for any formula slip (the smallest, dropping the skew, moves a pixel 1e-4).
constexpr double kPixelTol = 1e-9;

// Table 1 of the paper as a fixture.
class TableOneDevice : public ::testing::Test {
 protected:
  void SetUp() override {
    cal.camera = {520.7812, 520.6107, 330.9274, 237.5057, -0.1944};
    cal.T_eye_cam =
        make_rigid(Eigen::Matrix3d::Identity(), Eigen::Vector3d(-121.241, 2.0144, -20.8211));
    cal.scale_factor = 4.71428;
    cal.display_width = 430;
    cal.display_height = 240;
  }
  Calibration cal;
};

TEST(Eq9MarkerToEye, IsTheEyeCamTransformAfterTheCameraMarkerOne) {
  const Eigen::Matrix4d M2 =
      make_rigid(Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX()).toRotationMatrix(),
                 Eigen::Vector3d(-120, 2, -20));
  const Eigen::Matrix4d M1 =
      make_rigid(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()).toRotationMatrix(),
                 Eigen::Vector3d(10, 20, 400));
  const Eigen::Matrix4d M = marker_to_eye(M2, M1);
  const Eigen::Vector3d p(25, -25, 3);
  // Millimetre coordinates of a few hundred: 1e-9 mm covers rounding.
  EXPECT_NEAR((transform_point(M, p) - transform_point(M2, transform_point(M1, p))).norm(), 0.0,
              1e-9);
  // Order matters: M1 M2 is another transform (the rotations do not commute).
  EXPECT_GT((M1 * M2 - M).cwiseAbs().maxCoeff(), 1.0);
}

TEST(Eq10DepthReplacement, ReplacesOnlyTheTranslationZ) {
  Eigen::Matrix4d M;
  M << 0.36, 0.48, -0.80, 11.0,  //
      -0.80, 0.60, 0.00, 22.0,   //
      0.48, 0.64, 0.60, 379.0,   //
      0.0, 0.0, 0.0, 1.0;
  const Eigen::Matrix4d M_prime = rescale_depth(M, 400.0, 4.71428);
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) {
      if (r == 2 && c == 3) continue;
      EXPECT_EQ(M_prime(r, c), M(r, c)) << "entry (" << r << "," << c << ") changed";
    }
  }
  EXPECT_EQ(M_prime(2, 3), 400.0 * 4.71428);
}

TEST_F(TableOneDevice, Eq10UsesTheTrackedDepthNotTheEyeDepth) {
  // M's own t_z is 400 − 20.8211; Eq. 10 discards it for t_1z × scale = 400 × 4.71428.
  const Eigen::Matrix4d T_cam_marker =
      make_rigid(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 400));
  const Eigen::Matrix<double, 3, 4> P = display_projection(cal, T_cam_marker);
  const Eigen::Vector3d h = P * Eigen::Vector4d(0, 0, 0, 1);
  EXPECT_NEAR(h.z(), 400.0 * 4.71428, 1e-9);  // mm, rounding only
}

TEST_F(TableOneDevice, Eq11MarkerOriginLandsOnTheHandComputedPixel) {
  // Marker straight ahead at 400 mm (section 5.4), R_1 = I. By hand, with R_2 = I:
  //   M' translation = (−121.241, 2.0144, 400 × 4.71428)
  //   u = (520.7812 · −121.241 + −0.1944 · 2.0144) / 1885.712 + 330.9274
  //   v = (520.6107 · 2.0144) / 1885.712 + 237.5057
  const Eigen::Matrix4d T_cam_marker =
      make_rigid(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 400));
  const double Z = 400.0 * 4.71428;
  const double u = (520.7812 * -121.241 + -0.1944 * 2.0144) / Z + 330.9274;
  const double v = (520.6107 * 2.0144) / Z + 237.5057;
  const Eigen::Vector2d got = project_to_display(cal, T_cam_marker, Eigen::Vector3d::Zero());
  EXPECT_NEAR(got.x(), u, kPixelTol);
  EXPECT_NEAR(got.y(), v, kPixelTol);
  // The same numbers worked out separately to 4 decimals (python, double precision):
  // 297.4438, 238.0618 — near the bottom of the 240-row display, as the paper's model is.
  EXPECT_NEAR(got.x(), 297.4438, 1e-4);
  EXPECT_NEAR(got.y(), 238.0618, 1e-4);
}

TEST_F(TableOneDevice, Eq11RotatedMarkerCornerMatchesIndependentArithmetic) {
  // Marker turned 0.2 rad about the camera's z axis, at (10, −20, 400) mm; its corner
  // (25, 25, 0) of the paper's 50 mm marker.
  const double a = 0.2, c = std::cos(a), s = std::sin(a);
  const Eigen::Matrix4d T_cam_marker =
      make_rigid(Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(),
                 Eigen::Vector3d(10, -20, 400));
  // By hand: R = R_2 R_1 = R_1 (R_2 = I); t = t_2 + t_1 with t_z then replaced by t_1z × scale.
  const double X = (c * 25 - s * 25) + (10 - 121.241);
  const double Y = (s * 25 + c * 25) + (-20 + 2.0144);
  const double Z = 0.0 + 400.0 * 4.71428;  // the corner has z = 0 in the marker
  const double u = (520.7812 * X - 0.1944 * Y) / Z + 330.9274;
  const double v = 520.6107 * Y / Z + 237.5057;
  const Eigen::Vector2d got = project_to_display(cal, T_cam_marker, Eigen::Vector3d(25, 25, 0));
  EXPECT_NEAR(got.x(), u, kPixelTol);
  EXPECT_NEAR(got.y(), v, kPixelTol);

  // The 3×4 matrix itself, entry by entry: K_c [R_1 | t'].
  const Eigen::Matrix<double, 3, 4> P = display_projection(cal, T_cam_marker);
  const double tx = 10 - 121.241, ty = -20 + 2.0144, tz = 400.0 * 4.71428;
  Eigen::Matrix<double, 3, 4> expected;
  expected << 520.7812 * c - 0.1944 * s, -520.7812 * s - 0.1944 * c, 330.9274,
      520.7812 * tx - 0.1944 * ty + 330.9274 * tz,                          //
      520.6107 * s, 520.6107 * c, 237.5057, 520.6107 * ty + 237.5057 * tz,  //
      0, 0, 1, tz;
  // Entries up to ~6e5 (cx · t_z): relative 1e-12 is rounding level.
  EXPECT_TRUE(P.isApprox(expected, 1e-12)) << P << "\nexpected\n" << expected;
}

TEST_F(TableOneDevice, Eq10DrawsTheMarkerEdgeSmallerByTheScaleFactor) {
  // Consequence of Eq. 8 and Eq. 10 together: with depth t_1z × scale, a fronto-parallel
  // marker edge is drawn 1/scale as wide as the tracking camera images it.
  const Eigen::Matrix4d T_cam_marker =
      make_rigid(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, -100, 400));
  const Eigen::Vector3d a(-25, 25, 0), b(25, 25, 0);
  const double drawn =
      (project_to_display(cal, T_cam_marker, b) - project_to_display(cal, T_cam_marker, a)).norm();
  const double imaged =
      (project(cal.camera, T_cam_marker, b) - project(cal.camera, T_cam_marker, a)).norm();
  EXPECT_NEAR(drawn * cal.scale_factor, imaged, 1e-9);  // tens of pixels, rounding only
}

TEST_F(TableOneDevice, PointsBehindTheEyeHaveNoDisplayPixel) {
  // A marker behind the tracking camera gives a negative depth after Eq. 10.
  const Eigen::Matrix4d behind =
      make_rigid(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, -400));
  EXPECT_FALSE(project_to_display(cal, behind, Eigen::Vector3d::Zero()).allFinite());
  const Eigen::Matrix4d ahead = make_rigid(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 400));
  EXPECT_TRUE(project_to_display(cal, ahead, Eigen::Vector3d::Zero()).allFinite());
}

}  // namespace
}  // namespace ostd::model
