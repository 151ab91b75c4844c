#include "daemon/model/camera.hpp"

#include <limits>

#include <Eigen/Geometry>

#include "daemon/model/transform.hpp"

namespace ostd::model {

namespace {

Eigen::Vector2d no_image() {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  return {nan, nan};
}

}  // namespace

Eigen::Matrix3d Intrinsics::K() const {
  Eigen::Matrix3d k;
  k << fx, skew, cx,  //
      0.0, fy, cy,    //
      0.0, 0.0, 1.0;
  return k;
}

Eigen::Vector2d Distortion::distort(const Eigen::Vector2d& normalized) const {
  const double x = normalized.x();
  const double y = normalized.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  return {x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
          y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y};
}

Eigen::Matrix<double, 3, 4> perspective_matrix(const Intrinsics& intrinsics,
                                               const Eigen::Matrix4d& T_cam_world) {
  return intrinsics.K() * T_cam_world.topRows<3>();
}

Eigen::Vector2d project(const Intrinsics& intrinsics, const Eigen::Matrix4d& T_cam_world,
                        const Eigen::Vector3d& p_world) {
  const Eigen::Vector3d p = perspective_matrix(intrinsics, T_cam_world) * p_world.homogeneous();
  if (!(p.z() > 0.0)) return no_image();
  return p.hnormalized();
}

Eigen::Vector2d project(const Intrinsics& intrinsics, const Distortion& distortion,
                        const Eigen::Matrix4d& T_cam_marker, const Eigen::Vector3d& p_marker) {
  const Eigen::Vector3d p_cam = transform_point(T_cam_marker, p_marker);  // Eq. 4
  if (!(p_cam.z() > 0.0)) return no_image();
  const Eigen::Vector2d d = distortion.distort(p_cam.hnormalized());
  return (intrinsics.K() * d.homogeneous()).hnormalized();
}

}  // namespace ostd::model
