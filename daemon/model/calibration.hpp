#pragma once
// Everything the overlay needs to draw a marker-anchored object on the microdisplay, and
// the one call that turns a tracked marker pose into display pixels (Eq. 9–11).
// Conventions: see transform.hpp (T_a_b maps b into a; millimetres, radians).
// Reading and writing it as a file is daemon/calibration's job, not this module's.
#include <optional>

#include <Eigen/Core>

#include "daemon/model/camera.hpp"

namespace ostd::model {

struct Calibration {
  Intrinsics camera;      // K_c (= K_e by the paper's same-FOV assumption)
  Distortion distortion;  // of the tracking camera
  int image_width = 640, image_height = 480;
  Eigen::Matrix4d T_eye_cam = Eigen::Matrix4d::Identity();
  double scale_factor = 1.0;                      // Eq. 8
  int display_width = 430, display_height = 240;  // microdisplay pixels
  // A measured camera→display projection (display pixels ← tracking-camera mm), as SPAAM
  // gives for a human eye. When present it stands in for K_c M' of Eq. 11: the camera
  // and the display are rigid to each other, so one matrix serves every marker pose, and
  // T_eye_cam and scale_factor are not used for drawing.
  std::optional<Eigen::Matrix<double, 3, 4>> P_display_cam;
};

// K_c M' as one 3×4 matrix: display pixels ← marker mm, for this marker pose (Eq. 9–11);
// P_display_cam · T_cam_marker instead when the calibration has a measured projection.
// Homogeneous: divide by the third component (the modified eye depth) to get pixels.
Eigen::Matrix<double, 3, 4> display_projection(const Calibration&,
                                               const Eigen::Matrix4d& T_cam_marker);

// The display pixel of marker point p_marker (mm) for this marker pose. Not clipped to
// the display: a point may land outside 0..display_width × 0..display_height. Both
// components are NaN when the point is not in front of the eye (depth ≤ 0 after Eq. 10).
Eigen::Vector2d project_to_display(const Calibration&, const Eigen::Matrix4d& T_cam_marker,
                                   const Eigen::Vector3d& p_marker);

}  // namespace ostd::model
