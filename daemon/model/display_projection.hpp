#pragma once
// The steps of the paper's Eq. 9–11 one by one, for tests and for anyone who needs the
// intermediate transforms; calibration.hpp's display_projection() composes them.
// Conventions: see transform.hpp (T_a_b maps b into a; millimetres, radians).
#include <Eigen/Core>

#include "daemon/model/camera.hpp"

namespace ostd::model {

// Eq. 9: M = M2 M1 = T_eye_cam T_cam_marker, marker → eye.
Eigen::Matrix4d marker_to_eye(const Eigen::Matrix4d& T_eye_cam,
                              const Eigen::Matrix4d& T_cam_marker);

// Eq. 10: M' = M with the z of its translation replaced by t_1z × scale, where t_1z is the
// marker's depth in the tracking camera (z of T_cam_marker's translation). Rotation, t_x
// and t_y are M's unchanged. Note that M's own t_z (which includes the eye-camera offset)
// is discarded, as the paper does: the depth is the tracked one, magnified by the optics.
Eigen::Matrix4d rescale_depth(const Eigen::Matrix4d& M, double t1z, double scale_factor);

// Eq. 11: p_o = K_c M' P_m, as the 3×4 matrix K_c [R' t'].
Eigen::Matrix<double, 3, 4> display_matrix(const Intrinsics& K_c, const Eigen::Matrix4d& M_prime);

}  // namespace ostd::model
