#include "daemon/tracking/pose_filter.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "daemon/common/error.hpp"

namespace ostd::tracking {
namespace {

void require(bool ok, const char* name, double value, const char* expected) {
  if (!ok) {
    throw Error("pose filter: " + std::string(name) + " is " + std::to_string(value) +
                ", expected " + expected);
  }
}

// Smoothing factor of a first-order low-pass sampled with period te_s: the discrete
// form of tau·dx/dt = x_in - x, with tau = 1 / (2π cutoff).
double alpha(double te_s, double cutoff_hz) {
  const double tau_s = 1.0 / (2.0 * std::numbers::pi * cutoff_hz);
  return te_s / (te_s + tau_s);
}

// Rotation vector of a unit quaternion, angle in [0, π]. q and -q are the same rotation;
// taking the one with w ≥ 0 is what makes the delta the short way round, so a sign flip
// of the measured quaternion (Eigen picks the sign by the largest diagonal element,
// which changes near 180°) is no jump.
Eigen::Vector3d log_map(const Eigen::Quaterniond& q) {
  Eigen::Vector3d v = q.vec();
  double w = q.w();
  if (w < 0.0) {
    v = -v;
    w = -w;
  }
  const double n = v.norm();
  // Below this, 2·atan2(n, w)/n = 2/w to far better than double precision.
  if (n < 1e-9) return v * (2.0 / w);
  return v * (2.0 * std::atan2(n, w) / n);
}

Eigen::Quaterniond exp_map(const Eigen::Vector3d& r) {
  const double theta = r.norm();
  // sin(θ/2)/θ = 1/2 - θ²/48 + …: the series avoids 0/0 for tiny angles.
  const double k = theta < 1e-6 ? 0.5 - theta * theta / 48.0 : std::sin(0.5 * theta) / theta;
  return {std::cos(0.5 * theta), k * r.x(), k * r.y(), k * r.z()};
}

}  // namespace

PoseFilter::PoseFilter(const PoseFilterOptions& options) : options_(options) {
  const auto positive = [](double x) { return std::isfinite(x) && x > 0.0; };
  const auto non_negative = [](double x) { return std::isfinite(x) && x >= 0.0; };
  require(positive(options.min_cutoff_hz), "min_cutoff_hz", options.min_cutoff_hz,
          "a positive finite frequency in Hz");
  require(non_negative(options.beta_translation), "beta_translation", options.beta_translation,
          "a finite value >= 0 in s/mm");
  require(non_negative(options.beta_rotation), "beta_rotation", options.beta_rotation,
          "a finite value >= 0 in s/rad");
  require(positive(options.d_cutoff_hz), "d_cutoff_hz", options.d_cutoff_hz,
          "a positive finite frequency in Hz");
  require(non_negative(options.max_prediction_ms), "max_prediction_ms", options.max_prediction_ms,
          "a finite time >= 0 in ms");
  require(positive(options.reset_after_ms), "reset_after_ms", options.reset_after_ms,
          "a positive finite time in ms");
}

void PoseFilter::reset() {
  has_pose_ = false;
  has_velocity_ = false;
  velocity_mm_s_.setZero();
  angular_velocity_rad_s_.setZero();
}

Eigen::Matrix4d PoseFilter::update(const Eigen::Matrix4d& T_measured, int64_t t_us) {
  if (!T_measured.allFinite()) {
    throw Error("pose filter: the measured pose at t = " + std::to_string(t_us) +
                " us is not finite");
  }
  if (!options_.enabled) {
    measured_pose_ = T_measured;
    last_t_us_ = t_us;
    has_pose_ = true;
    return T_measured;
  }

  const Eigen::Vector3d p = T_measured.topRightCorner<3, 1>();
  // solvePnP's rotation is orthonormal to rounding; normalising keeps it a unit
  // quaternion whatever comes in, so the output stays a rotation.
  const Eigen::Quaterniond q =
      Eigen::Quaterniond(Eigen::Matrix3d(T_measured.topLeftCorner<3, 3>())).normalized();

  const double reset_after_us = options_.reset_after_ms * 1000.0;
  const bool restart =
      !has_pose_ || t_us <= last_t_us_ || static_cast<double>(t_us - last_t_us_) > reset_after_us;
  if (restart) {
    reset();
    translation_ = p;
    rotation_ = q;
  } else {
    const double te_s = static_cast<double>(t_us - last_t_us_) * 1e-6;
    const Eigen::Vector3d v = (p - measured_translation_) / te_s;
    const Eigen::Vector3d w = log_map(measured_rotation_.conjugate() * q) / te_s;
    if (has_velocity_) {
      const double a_d = alpha(te_s, options_.d_cutoff_hz);
      velocity_mm_s_ += a_d * (v - velocity_mm_s_);
      angular_velocity_rad_s_ += a_d * (w - angular_velocity_rad_s_);
    } else {
      // Starting the velocity at the first difference rather than at 0 (the usual One
      // Euro start) lets the cutoff rise at once when the marker is found again while
      // the head moves, instead of lagging for ~1/(2π d_cutoff).
      velocity_mm_s_ = v;
      angular_velocity_rad_s_ = w;
      has_velocity_ = true;
    }

    const double a_t =
        alpha(te_s, options_.min_cutoff_hz + options_.beta_translation * velocity_mm_s_.norm());
    translation_ += a_t * (p - translation_);

    const double a_r = alpha(
        te_s, options_.min_cutoff_hz + options_.beta_rotation * angular_velocity_rad_s_.norm());
    rotation_ = (rotation_ * exp_map(a_r * log_map(rotation_.conjugate() * q))).normalized();
  }

  measured_translation_ = p;
  measured_rotation_ = q;
  measured_pose_ = T_measured;
  last_t_us_ = t_us;
  has_pose_ = true;
  return compose(translation_, rotation_);
}

Eigen::Matrix4d PoseFilter::predict(int64_t t_us) const {
  if (!has_pose_) throw Error("pose filter: predict() called before any pose was given");
  if (!options_.enabled) return measured_pose_;
  const double dt_s = std::clamp(static_cast<double>(t_us - last_t_us_) * 1e-6, 0.0,
                                 options_.max_prediction_ms * 1e-3);
  return compose(translation_ + velocity_mm_s_ * dt_s,
                 (rotation_ * exp_map(angular_velocity_rad_s_ * dt_s)).normalized());
}

Eigen::Matrix4d PoseFilter::compose(const Eigen::Vector3d& translation,
                                    const Eigen::Quaterniond& rotation) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = rotation.toRotationMatrix();
  T.topRightCorner<3, 1>() = translation;
  return T;
}

PoseFilterOptions filter_options(const config::FilterConfig& filter) {
  PoseFilterOptions o;
  o.enabled = filter.enabled;
  o.min_cutoff_hz = filter.min_cutoff_hz;
  o.beta_translation = filter.beta_translation;
  o.beta_rotation = filter.beta_rotation;
  o.d_cutoff_hz = filter.d_cutoff_hz;
  o.max_prediction_ms = filter.max_prediction_ms;
  o.reset_after_ms = filter.reset_after_ms;
  return o;
}

}  // namespace ostd::tracking
