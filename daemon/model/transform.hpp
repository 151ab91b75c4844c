#pragma once
// Rigid transforms as 4×4 homogeneous matrices.
//
// Convention for the whole model: `T_a_b` maps b-coordinates into a, p_a = T_a_b p_b.
// So T_cam_marker is the paper's [Rt]_{c←m} (Eq. 4), T_eye_cam its [Rt]_{e←c}, and
// chains read right to left with matching inner letters: T_eye_marker = T_eye_cam T_cam_marker.
// Lengths are millimetres, angles radians.
#include <cmath>

#include <numbers>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/LU>

namespace ostd::model {

// [R t; 0 0 0 1].
inline Eigen::Matrix4d make_rigid(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = R;
  T.topRightCorner<3, 1>() = t;
  return T;
}

// Inverse of a rigid transform, [Rᵀ −Rᵀt]. Uses the transpose rather than a general
// inverse because R is a rotation; the caller is responsible for T being rigid.
inline Eigen::Matrix4d invert_rigid(const Eigen::Matrix4d& T) {
  const Eigen::Matrix3d Rt = T.topLeftCorner<3, 3>().transpose();
  return make_rigid(Rt, -Rt * T.topRightCorner<3, 1>());
}

// The angle of the rotation that takes b to a, degrees: from its quaternion, which is
// accurate near 0, where acos of the trace loses half the digits.
inline double rotation_angle_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  const Eigen::Quaterniond q(a * b.transpose());
  return 2.0 * std::atan2(q.vec().norm(), std::abs(q.w())) * 180.0 / std::numbers::pi;
}
// The same for the rotation blocks of two rigid transforms.
inline double rotation_angle_deg(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  return rotation_angle_deg(Eigen::Matrix3d(a.topLeftCorner<3, 3>()),
                            Eigen::Matrix3d(b.topLeftCorner<3, 3>()));
}

// p_a = T_a_b p_b for a 3-D point (not a direction).
inline Eigen::Vector3d transform_point(const Eigen::Matrix4d& T_a_b, const Eigen::Vector3d& p_b) {
  return T_a_b.topLeftCorner<3, 3>() * p_b + T_a_b.topRightCorner<3, 1>();
}

// Default tolerance of is_rigid. A rotation written with 7 or more significant digits
// passes; a deviation of 1e-6 changes lengths by one part in a million, 0.4 µm at the
// paper's 400 mm working distance, far below anything the tracking can resolve.
inline constexpr double kRigidTolerance = 1e-6;

// True when every entry is finite, the rotation block is orthonormal (RᵀR = I) with
// det R = +1 (no reflection), and the last row is 0 0 0 1, all within `tolerance`.
inline bool is_rigid(const Eigen::Matrix4d& T, double tolerance = kRigidTolerance) {
  if (!T.allFinite()) return false;
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  if (((R.transpose() * R) - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > tolerance) {
    return false;
  }
  if (std::abs(R.determinant() - 1.0) > tolerance) return false;
  const Eigen::RowVector4d last_row(0.0, 0.0, 0.0, 1.0);
  return (T.row(3) - last_row).cwiseAbs().maxCoeff() <= tolerance;
}

}  // namespace ostd::model
