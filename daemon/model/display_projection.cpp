#include "daemon/model/display_projection.hpp"

#include <limits>

#include <Eigen/Geometry>

#include "daemon/model/calibration.hpp"

namespace ostd::model {

Eigen::Matrix4d marker_to_eye(const Eigen::Matrix4d& T_eye_cam,
                              const Eigen::Matrix4d& T_cam_marker) {
  return T_eye_cam * T_cam_marker;
}

Eigen::Matrix4d rescale_depth(const Eigen::Matrix4d& M, double t1z, double scale_factor) {
  Eigen::Matrix4d M_prime = M;
  M_prime(2, 3) = t1z * scale_factor;
  return M_prime;
}

Eigen::Matrix<double, 3, 4> display_matrix(const Intrinsics& K_c, const Eigen::Matrix4d& M_prime) {
  return K_c.K() * M_prime.topRows<3>();
}

Eigen::Matrix<double, 3, 4> display_projection(const Calibration& calibration,
                                               const Eigen::Matrix4d& T_cam_marker) {
  if (calibration.P_display_cam) return *calibration.P_display_cam * T_cam_marker;
  const Eigen::Matrix4d M = marker_to_eye(calibration.T_eye_cam, T_cam_marker);  // Eq. 9
  const Eigen::Matrix4d M_prime =
      rescale_depth(M, T_cam_marker(2, 3), calibration.scale_factor);  // Eq. 10
  return display_matrix(calibration.camera, M_prime);                  // Eq. 11, K_e = K_c
}

Eigen::Vector2d project_to_display(const Calibration& calibration,
                                   const Eigen::Matrix4d& T_cam_marker,
                                   const Eigen::Vector3d& p_marker) {
  const Eigen::Vector3d p = display_projection(calibration, T_cam_marker) * p_marker.homogeneous();
  if (!(p.z() > 0.0)) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    return {nan, nan};
  }
  return p.hnormalized();
}

}  // namespace ostd::model
