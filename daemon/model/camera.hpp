#pragma once
// The pinhole camera of the paper's section 4.1–4.2 (Eq. 1–4), plus the lens distortion
// of the tracking camera in OpenCV's model, so that a calibration made with OpenCV means
// the same thing here. Conventions: see transform.hpp.
#include <Eigen/Core>

namespace ostd::model {

// Eq. 3: K = [s_x f, γ, u0; 0, s_y f, v0; 0, 0, 1], in pixels.
struct Intrinsics {
  double fx = 0.0;    // s_x f
  double fy = 0.0;    // s_y f
  double cx = 0.0;    // u0
  double cy = 0.0;    // v0
  double skew = 0.0;  // γ (OpenCV's own calibration fixes it to 0; the paper's is −0.1944)

  Eigen::Matrix3d K() const;
};

// OpenCV's five-coefficient model (k1 k2 p1 p2 k3, the order of cv::calibrateCamera's
// distCoeffs): radial k1, k2, k3 and tangential p1, p2, applied to normalised image
// coordinates (x/z, y/z) before K.
struct Distortion {
  double k1 = 0.0;
  double k2 = 0.0;
  double p1 = 0.0;
  double p2 = 0.0;
  double k3 = 0.0;

  // Normalised undistorted (x', y') → normalised distorted (x'', y'').
  Eigen::Vector2d distort(const Eigen::Vector2d& normalized) const;
  bool is_zero() const { return k1 == 0.0 && k2 == 0.0 && p1 == 0.0 && p2 == 0.0 && k3 == 0.0; }
};

// Eq. 2: P = K [R t], the 3×4 perspective matrix of a camera at pose T_cam_world.
Eigen::Matrix<double, 3, 4> perspective_matrix(const Intrinsics& intrinsics,
                                               const Eigen::Matrix4d& T_cam_world);

// Eq. 1: p_i = P p_w, dehomogenised to pixels. Ideal pinhole, no distortion. A point
// that is not in front of the camera (z ≤ 0 in camera coordinates) has no image; both
// components are then NaN so that a caller cannot mistake the mirrored point for a pixel.
Eigen::Vector2d project(const Intrinsics& intrinsics, const Eigen::Matrix4d& T_cam_world,
                        const Eigen::Vector3d& p_world);

// Eq. 4 followed by the distorted pinhole: where the tracking camera's real lens images
// marker point p_m, i.e. what cv::projectPoints computes (with K's skew added). NaN for
// points not in front of the camera, as in project().
Eigen::Vector2d project(const Intrinsics& intrinsics, const Distortion& distortion,
                        const Eigen::Matrix4d& T_cam_marker, const Eigen::Vector3d& p_marker);

}  // namespace ostd::model
