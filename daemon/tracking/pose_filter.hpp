#pragma once
// Smooths the marker pose and predicts it to the moment the frame is on the display.
// An optical see-through display lays the overlay over the real jaw, so every bit of
// pose jitter shows as a shaking overlay and every millisecond of lag as an overlay
// that trails the jaw. The filter is the One Euro filter (Casiez, Roussel, Vogel,
// CHI 2012): a first-order low-pass whose cutoff grows with the filtered speed, so it
// smooths hard at rest, where jitter is visible, and little in motion, where lag is.
//
// Translation is one filter over the 3-vector (speed = norm of the filtered velocity);
// rotation is filtered on the rotation manifold: the filtered rotation moves by alpha of
// the rotation vector from it to the measurement. Both velocities are estimated from
// consecutive measurements, not from the measurement minus the previous filtered value
// (a common reading of the paper): on a ramp the latter overstates the speed by
// 1 + tau/Te (5.8 times at the rest cutoff at 30 fps), which would make the prediction
// overshoot.
//
// Everything is driven by the timestamps passed in, never by a clock read, so a replay
// gives the same poses.
#include <cstdint>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "daemon/config/config.hpp"

namespace ostd::tracking {

struct PoseFilterOptions {
  // false: update() returns the measurement, predict() returns the last measurement
  // unchanged, and the speeds are 0.
  bool enabled = true;
  // Cutoff at rest, translation and rotation. With 30 fps input it leaves 31 % of the
  // measurement noise (the steady-state ratio of a low-pass with alpha = 0.17).
  double min_cutoff_hz = 1.0;
  // How fast the cutoff rises with speed (Hz per mm/s, i.e. s/mm; Hz per rad/s). Chosen
  // with tests/tracking/test_pose_filter.cpp (30 fps, noise σ 0.05 mm and 0.1° per axis):
  // at rest the speed estimate is only noise, so the cutoff stays near 1 Hz and the
  // filtered jitter is 33 % of the raw jitter in translation and 36 % in rotation (goal
  // < 40 %; a fixed 1 Hz low-pass gives 31 %). At 100 mm/s the cutoff is 1 + 0.2·100 =
  // 21 Hz and the lag 0.76 mm (goal < 1 mm; fixed 1 Hz: 15.9 mm); at 60°/s it is
  // 1 + 20·1.05 = 22 Hz and the lag 0.44° (fixed 1 Hz: 9.5°), 0.4 mm at the implant
  // ~52 mm from the marker. Larger betas cut the lag further but let more noise through
  // at rest: beta_rotation 50 already leaves 42 % of the rotation jitter.
  double beta_translation = 0.2;  // s/mm
  double beta_rotation = 20.0;    // s/rad
  // Cutoff of the velocity estimate, which sets the cutoff of the pose filter and is
  // the velocity of the prediction.
  double d_cutoff_hz = 1.0;
  // predict() never extrapolates further than this past the last measurement: a
  // constant-velocity guess is only good for a few frames.
  double max_prediction_ms = 50.0;
  // A gap between measurements longer than this restarts the filter: no smoothing, and
  // no velocity, across a lost marker.
  double reset_after_ms = 250.0;
};

class PoseFilter {
 public:
  // Throws ostd::Error naming an option whose value is out of range or not finite.
  explicit PoseFilter(const PoseFilterOptions& options = {});

  // The measured pose (a rigid transform, marker → camera, millimetres) of the frame
  // captured at t_us (monotonic microseconds). Returns the filtered pose at t_us. The
  // first measurement, one after a gap longer than reset_after_ms and one whose time is
  // not after the previous one's restart the filter and are returned as they are (to
  // rounding: every output is rebuilt from a unit quaternion, so it stays rigid).
  // Throws ostd::Error, leaving the filter as it was, for a non-finite measurement.
  Eigen::Matrix4d update(const Eigen::Matrix4d& T_measured, int64_t t_us);

  // The filtered pose extrapolated with constant linear and angular velocity to t_us,
  // which is clamped to [last update, last update + max_prediction_ms]. Throws
  // ostd::Error when there is no pose (before the first update, after reset()).
  Eigen::Matrix4d predict(int64_t t_us) const;

  // Forget everything, e.g. when the marker is lost.
  void reset();

  bool has_pose() const { return has_pose_; }
  const PoseFilterOptions& options() const { return options_; }

  // The filtered speeds (0 when disabled or right after a restart), for logs and tests.
  double linear_speed_mm_s() const { return velocity_mm_s_.norm(); }
  double angular_speed_rad_s() const { return angular_velocity_rad_s_.norm(); }

 private:
  static Eigen::Matrix4d compose(const Eigen::Vector3d& translation,
                                 const Eigen::Quaterniond& rotation);

  PoseFilterOptions options_;
  bool has_pose_ = false;
  bool has_velocity_ = false;  // false until the second measurement after a restart
  int64_t last_t_us_ = 0;
  // The last measurement, for the velocity and for the disabled filter.
  Eigen::Vector3d measured_translation_ = Eigen::Vector3d::Zero();
  Eigen::Quaterniond measured_rotation_ = Eigen::Quaterniond::Identity();
  Eigen::Matrix4d measured_pose_ = Eigen::Matrix4d::Identity();
  // The filter state.
  Eigen::Vector3d translation_ = Eigen::Vector3d::Zero();
  Eigen::Quaterniond rotation_ = Eigen::Quaterniond::Identity();
  Eigen::Vector3d velocity_mm_s_ = Eigen::Vector3d::Zero();
  // In the marker frame (body frame): rotation(t + dt) = rotation(t) · exp(ω dt).
  Eigen::Vector3d angular_velocity_rad_s_ = Eigen::Vector3d::Zero();
};

// The options the config's [filter] table asks for.
PoseFilterOptions filter_options(const config::FilterConfig& filter);

}  // namespace ostd::tracking
