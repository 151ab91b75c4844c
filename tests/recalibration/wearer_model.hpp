#pragma once
// The wearer the recalibration tests script: a true eye←camera projection for a human eye
// behind the optics, and the head poses at which that eye sees the marked point at a
// given display pixel. A head pose is the marker's pose in the tracking camera, since
// the camera and the display move with the head.
#include <Eigen/Core>

namespace ostd::test {

// Eye depths (mm) of the marked point for the guidance's "from closer" and "from farther
// away": the paper's 400 mm working distance, 60 mm nearer and farther.
inline constexpr double kNearMm = 340.0;
inline constexpr double kFarMm = 460.0;

class Wearer {
 public:
  // The truth: a display seen with a focal length of 700 px and its centre at (215, 120)
  // on the 430×240 microdisplay (a 34° wide view), the eye 30 mm left of, 15 mm below and
  // 10 mm behind the tracking camera, turned 2° about y and −1.5° about x.
  Wearer();

  // Display pixels ← tracking-camera mm, the projection a recalibration should find.
  Eigen::Matrix<double, 3, 4> P_display_cam() const { return P_; }

  // The marker pose (case frame → camera, mm) at which the eye sees `point_mm` of the case
  // frame at display pixel `seen_px`, the point `depth_mm` in front of the eye; the marker
  // faces the camera, tilted 20° about its x and 10° about its y axis so that its pose
  // has no planar ambiguity.
  Eigen::Matrix4d head_pose(const Eigen::Vector2d& seen_px, double depth_mm,
                            const Eigen::Vector3d& point_mm = Eigen::Vector3d::Zero()) const;

 private:
  Eigen::Matrix3d K_;
  Eigen::Matrix4d T_eye_cam_;
  Eigen::Matrix<double, 3, 4> P_;
};

// The largest difference in display pixels between the projections of `a` and `b` over
// the working volume of the default targets: display pixels 54..376 × 60..180 seen from
// kNearMm to kFarMm, back-projected through `truth`.
double max_reprojection_difference_px(const Eigen::Matrix<double, 3, 4>& a,
                                      const Eigen::Matrix<double, 3, 4>& truth);

}  // namespace ostd::test
