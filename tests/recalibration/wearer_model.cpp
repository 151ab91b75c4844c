#include "tests/recalibration/wearer_model.hpp"

#include <algorithm>
#include <numbers>

#include <Eigen/Geometry>

namespace ostd::test {
namespace {

double rad(double deg) {
  return deg * std::numbers::pi / 180.0;
}

// The camera-frame point seen at `px` from `depth_mm` in front of the eye.
Eigen::Vector3d back_project(const Eigen::Matrix3d& K, const Eigen::Matrix4d& T_eye_cam,
                             const Eigen::Vector2d& px, double depth_mm) {
  const Eigen::Vector3d p_eye = depth_mm * (K.inverse() * px.homogeneous());
  return (T_eye_cam.inverse() * p_eye.homogeneous()).head<3>();
}

}  // namespace

Wearer::Wearer() {
  K_ << 700, 0, 215, 0, 700, 120, 0, 0, 1;
  T_eye_cam_.setIdentity();
  T_eye_cam_.topLeftCorner<3, 3>() = (Eigen::AngleAxisd(rad(2.0), Eigen::Vector3d::UnitY()) *
                                      Eigen::AngleAxisd(rad(-1.5), Eigen::Vector3d::UnitX()))
                                         .toRotationMatrix();
  // The camera's centre in eye coordinates is (30, 15, 10) mm: t = −R · c.
  T_eye_cam_.topRightCorner<3, 1>() =
      -T_eye_cam_.topLeftCorner<3, 3>() * Eigen::Vector3d(30.0, 15.0, 10.0);
  P_ = K_ * T_eye_cam_.topRows<3>();
}

Eigen::Matrix4d Wearer::head_pose(const Eigen::Vector2d& seen_px, double depth_mm,
                                  const Eigen::Vector3d& point_mm) const {
  const Eigen::Vector3d p_cam = back_project(K_, T_eye_cam_, seen_px, depth_mm);
  // Facing the camera (the sim's convention: diag(1, −1, −1)), then tilted.
  const Eigen::Matrix3d R = Eigen::Vector3d(1, -1, -1).asDiagonal() *
                            Eigen::AngleAxisd(rad(20.0), Eigen::Vector3d::UnitX()) *
                            Eigen::AngleAxisd(rad(10.0), Eigen::Vector3d::UnitY());
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = R;
  T.topRightCorner<3, 1>() = p_cam - R * point_mm;
  return T;
}

double max_reprojection_difference_px(const Eigen::Matrix<double, 3, 4>& a,
                                      const Eigen::Matrix<double, 3, 4>& truth) {
  // The truth's eye: its K and pose from P = K [R t] by the projection's own rows.
  const Eigen::Matrix3d M = truth.leftCols<3>();
  double worst = 0.0;
  for (double u = 54; u <= 376; u += 23) {
    for (double v = 60; v <= 180; v += 20) {
      for (double depth = kNearMm; depth <= kFarMm; depth += 20) {
        // X with truth · X = depth · (u, v, 1): the point seen there from that depth (P's
        // third row gives the depth, as K(2,2) = 1 and R's rows are unit).
        const Eigen::Vector3d X = M.inverse() * (depth * Eigen::Vector3d(u, v, 1.0) - truth.col(3));
        const Eigen::Vector2d pa = (a * X.homogeneous()).hnormalized();
        worst = std::max(worst, (pa - Eigen::Vector2d(u, v)).norm());
      }
    }
  }
  return worst;
}

}  // namespace ostd::test
