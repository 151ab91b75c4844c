#include "daemon/model/eye_calibration.hpp"

#include <cmath>
#include <string>

#include "daemon/common/error.hpp"
#include "daemon/model/transform.hpp"

namespace ostd::model {

Eigen::Matrix4d compute_T_eye_cam(const Eigen::Matrix4d& T_eye_marker,
                                  const Eigen::Matrix4d& T_cam_marker) {
  if (!is_rigid(T_eye_marker)) throw Error("compute_T_eye_cam: T_eye_marker is not rigid");
  if (!is_rigid(T_cam_marker)) throw Error("compute_T_eye_cam: T_cam_marker is not rigid");
  return T_eye_marker * invert_rigid(T_cam_marker);
}

double projected_edge_width(const Intrinsics& intrinsics, const Eigen::Matrix4d& T_screen_marker,
                            const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector2d pa = project(intrinsics, T_screen_marker, a);
  const Eigen::Vector2d pb = project(intrinsics, T_screen_marker, b);
  if (!pa.allFinite() || !pb.allFinite()) {
    throw Error("projected_edge_width: the marker edge is not in front of the camera");
  }
  return (pb - pa).norm();
}

double scale_factor(double w_eu, double w_ou) {
  if (!(std::isfinite(w_eu) && w_eu > 0.0) || !(std::isfinite(w_ou) && w_ou > 0.0)) {
    throw Error("scale_factor: widths must be finite and > 0 pixels, got W_eu = " +
                std::to_string(w_eu) + ", W_ou = " + std::to_string(w_ou));
  }
  return w_eu / w_ou;
}

}  // namespace ostd::model
