// Eq. 1–4: the pinhole camera with skew, and the tracking camera's OpenCV distortion.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>

#include "daemon/model/camera.hpp"
#include "daemon/model/transform.hpp"

namespace ostd::model {
namespace {

// Pixel results are a few hundred pixels computed in a handful of double operations;
// rounding is ~1e-13 px, so 1e-9 px leaves room for reordered arithmetic while any
// formula slip (a swapped term, a missing skew) shows up as ≥ 1e-4 px.
constexpr double kPixelTol = 1e-9;

// The paper's Table 1 camera.
Intrinsics table1() {
  return {520.7812, 520.6107, 330.9274, 237.5057, -0.1944};
}

TEST(Eq3Intrinsics, KPlacesFocalLengthsSkewAndPrincipalPointAsTheEquation) {
  const Eigen::Matrix3d K = table1().K();
  EXPECT_EQ(K(0, 0), 520.7812);  // s_x f
  EXPECT_EQ(K(0, 1), -0.1944);   // γ
  EXPECT_EQ(K(0, 2), 330.9274);  // u0
  EXPECT_EQ(K(1, 0), 0.0);
  EXPECT_EQ(K(1, 1), 520.6107);  // s_y f
  EXPECT_EQ(K(1, 2), 237.5057);  // v0
  EXPECT_EQ(K(2, 0), 0.0);
  EXPECT_EQ(K(2, 1), 0.0);
  EXPECT_EQ(K(2, 2), 1.0);
}

TEST(Eq1And2Pinhole, ProjectsKnownPointsLikeHandComputedKRt) {
  const Intrinsics in = table1();
  // A camera turned 0.3 rad about its y axis and shifted: p_cam = R p_world + t.
  const double a = 0.3, c = std::cos(a), s = std::sin(a);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Vector3d t(15.0, -8.0, 420.0);
  const Eigen::Matrix4d T_cam_world = make_rigid(R, t);

  const std::vector<Eigen::Vector3d> points = {
      {0, 0, 0}, {25, 25, 0}, {-25, 25, 0}, {40, -30, 12}, {-60, 10, -35}};
  for (const Eigen::Vector3d& p : points) {
    // By hand: rotation about y is [c 0 s; 0 1 0; -s 0 c].
    const double x = c * p.x() + s * p.z() + 15.0;
    const double y = p.y() - 8.0;
    const double z = -s * p.x() + c * p.z() + 420.0;
    const double u = (520.7812 * x - 0.1944 * y) / z + 330.9274;
    const double v = 520.6107 * y / z + 237.5057;

    const Eigen::Vector2d got = project(in, T_cam_world, p);
    EXPECT_NEAR(got.x(), u, kPixelTol) << "point " << p.transpose();
    EXPECT_NEAR(got.y(), v, kPixelTol) << "point " << p.transpose();

    // Eq. 1 literally: P p_w is homogeneous, its third component the depth z.
    const Eigen::Vector3d h = perspective_matrix(in, T_cam_world) * p.homogeneous();
    EXPECT_NEAR(h.z(), z, 1e-9);  // mm; same rounding argument as kPixelTol
    EXPECT_NEAR(h.x() / h.z(), u, kPixelTol);
    EXPECT_NEAR(h.y() / h.z(), v, kPixelTol);
  }
}

TEST(Eq1And2Pinhole, PointsBehindOrOnTheCameraPlaneHaveNoImage) {
  const Eigen::Matrix4d T = make_rigid(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, -5));
  EXPECT_FALSE(project(table1(), T, Eigen::Vector3d(1, 2, 0)).allFinite());  // z = -5
  EXPECT_FALSE(project(table1(), T, Eigen::Vector3d(1, 2, 5)).allFinite());  // z = 0
  EXPECT_TRUE(project(table1(), T, Eigen::Vector3d(1, 2, 6)).allFinite());   // z = 1
  EXPECT_FALSE(project(table1(), Distortion{}, T, Eigen::Vector3d(1, 2, 0)).allFinite());
}

TEST(Eq4MarkerToCamera, ZeroDistortionProjectionEqualsThePinhole) {
  const Eigen::Matrix4d T_cam_marker =
      make_rigid(Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix(),
                 Eigen::Vector3d(-12, 30, 380));
  const Eigen::Vector3d p(25, -25, 0);
  const Eigen::Vector2d a = project(table1(), Distortion{}, T_cam_marker, p);
  const Eigen::Vector2d b = project(table1(), T_cam_marker, p);
  EXPECT_NEAR((a - b).norm(), 0.0, kPixelTol);
}

TEST(Distortion, MatchesOpenCvsFormulaComputedByHand) {
  const Distortion d{0.1, -0.05, 0.002, -0.003, 0.01};
  const double x = 0.3, y = -0.2, r2 = x * x + y * y;  // r2 = 0.13
  const double radial = 1 + 0.1 * r2 - 0.05 * r2 * r2 + 0.01 * r2 * r2 * r2;
  const double xd = x * radial + 2 * 0.002 * x * y + (-0.003) * (r2 + 2 * x * x);
  const double yd = y * radial + 0.002 * (r2 + 2 * y * y) + 2 * (-0.003) * x * y;
  const Eigen::Vector2d got = d.distort({x, y});
  // Normalised coordinates of order 0.3: rounding ~1e-17, so 1e-14 is generous.
  EXPECT_NEAR(got.x(), xd, 1e-14);
  EXPECT_NEAR(got.y(), yd, 1e-14);
  EXPECT_TRUE(Distortion{}.is_zero());
  EXPECT_FALSE(d.is_zero());
}

TEST(Distortion, ProjectionAgreesWithCvProjectPoints) {
  // cv::projectPoints has no skew term, so compare with skew 0; this pins the coefficient
  // order (k1 k2 p1 p2 k3) and the sign conventions to OpenCV's, which produced the file.
  const Intrinsics in{520.7812, 520.6107, 330.9274, 237.5057, 0.0};
  const Distortion d{-0.12, 0.08, 0.0015, -0.0009, -0.02};
  const Eigen::Vector3d rvec(0.2, -0.3, 0.1);
  const Eigen::Vector3d tvec(20, -10, 400);
  const Eigen::Matrix4d T =
      make_rigid(Eigen::AngleAxisd(rvec.norm(), rvec.normalized()).toRotationMatrix(), tvec);

  std::vector<cv::Point3d> object = {{0, 0, 0},     {25, 25, 0},  {-25, 25, 0},
                                     {-25, -25, 0}, {25, -25, 0}, {60, 40, 10}};
  std::vector<cv::Point2d> image;
  const cv::Matx33d K(in.fx, 0, in.cx, 0, in.fy, in.cy, 0, 0, 1);
  const cv::Matx<double, 1, 5> D(d.k1, d.k2, d.p1, d.p2, d.k3);
  cv::projectPoints(object, cv::Vec3d(rvec.x(), rvec.y(), rvec.z()),
                    cv::Vec3d(tvec.x(), tvec.y(), tvec.z()), K, D, image);
  for (size_t i = 0; i < object.size(); ++i) {
    const Eigen::Vector2d got =
        project(in, d, T, Eigen::Vector3d(object[i].x, object[i].y, object[i].z));
    // OpenCV goes through Rodrigues and its own operation order: agreement to 1e-8 px
    // is float-rounding level for these magnitudes; a wrong term is off by > 1e-3 px.
    EXPECT_NEAR(got.x(), image[i].x, 1e-8) << "point " << i;
    EXPECT_NEAR(got.y(), image[i].y, 1e-8) << "point " << i;
  }
}

TEST(RigidTransform, InverseComposesToIdentityAndMapsPointsBack) {
  const Eigen::Matrix4d T = make_rigid(
      Eigen::AngleAxisd(1.1, Eigen::Vector3d(0.3, -1, 0.5).normalized()).toRotationMatrix(),
      Eigen::Vector3d(-121.241, 2.0144, -20.8211));
  // Products of a few unit-scale rotations and ~100 mm translations: 1e-12 covers rounding.
  EXPECT_TRUE((T * invert_rigid(T)).isIdentity(1e-12));
  EXPECT_TRUE((invert_rigid(T) * T).isIdentity(1e-12));
  const Eigen::Vector3d p(3, -4, 250);
  EXPECT_NEAR((transform_point(invert_rigid(T), transform_point(T, p)) - p).norm(), 0.0, 1e-12);
  EXPECT_TRUE(is_rigid(T));
}

TEST(RigidTransform, IsRigidRejectsReflectionScaleBadLastRowAndNaN) {
  Eigen::Matrix4d reflection = Eigen::Matrix4d::Identity();
  reflection(0, 0) = -1;  // orthonormal but det −1
  EXPECT_FALSE(is_rigid(reflection));

  Eigen::Matrix4d scaled = Eigen::Matrix4d::Identity();
  scaled.topLeftCorner<3, 3>() *= 1.001;
  EXPECT_FALSE(is_rigid(scaled));

  Eigen::Matrix4d projective = Eigen::Matrix4d::Identity();
  projective(3, 2) = 0.01;
  EXPECT_FALSE(is_rigid(projective));

  Eigen::Matrix4d nan = Eigen::Matrix4d::Identity();
  nan(1, 3) = std::nan("");
  EXPECT_FALSE(is_rigid(nan));

  // Table 1's own matrix, with its ~1e-17 off-diagonal entries, is rigid within tolerance.
  Eigen::Matrix4d table;
  table << 1, -8.6736e-019, 0, -121.241,     //
      2.6020e-018, 1, -1.1652e-017, 2.0144,  //
      0, 1.1926e-017, 1, -20.8211,           //
      0, 0, 0, 1;
  EXPECT_TRUE(is_rigid(table));
}

}  // namespace
}  // namespace ostd::model
