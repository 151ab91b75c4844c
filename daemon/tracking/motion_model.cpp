#include "daemon/tracking/motion_model.hpp"

#include <cmath>
#include <numbers>

#include "daemon/model/transform.hpp"

namespace ostd::tracking {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

}  // namespace

MotionModel::MotionModel(const MotionLimits& limits, double focal_px)
    : limits_(limits), focal_px_(focal_px) {}

void MotionModel::reset() {
  has_previous_ = false;
}

double MotionModel::elapsed_s(int64_t now_us) const {
  if (!has_previous_ || now_us <= t_us_) return -1;
  const double dt = static_cast<double>(now_us - t_us_) * 1e-6;
  return dt * 1e3 > limits_.max_gap_ms ? -1 : dt;
}

bool MotionModel::image_continues(const ImageFootprint& footprint, int64_t now_us) const {
  const double dt = elapsed_s(now_us);
  if (dt < 0 || !(footprint.side_px > 0) || !(footprint_.side_px > 0)) return false;
  if (footprint.marker != footprint_.marker) return true;
  const double turn = limits_.max_rotation_deg_s * kDegToRad * dt;  // radians
  const double distance = std::max(1.0, pose_.topRightCorner<3, 1>().norm());
  const double advance = limits_.max_speed_mm_s * dt / distance;  // relative
  // A turn of the head sweeps the image by f·angle; its own motion by f·v·dt/z.
  const double max_shift = focal_px_ * (turn + advance) +
                           limits_.image_noise_fraction * footprint_.side_px +
                           limits_.image_noise_px;
  if ((footprint.centre - footprint_.centre).norm() > max_shift) return false;
  // Nearer or further changes the size by the relative advance; a turn foreshortens.
  const double max_scale = advance + turn + limits_.size_noise_fraction;
  return std::abs(std::log(footprint.side_px / footprint_.side_px)) <= max_scale;
}

bool MotionModel::pose_continues(const Eigen::Matrix4d& T_cam_case, int64_t now_us) const {
  const double dt = elapsed_s(now_us);
  if (dt < 0) return false;
  const Eigen::Vector3d before = pose_.topRightCorner<3, 1>();
  const Eigen::Vector3d after = T_cam_case.topRightCorner<3, 1>();
  const double turn = limits_.max_rotation_deg_s * kDegToRad * dt;
  // The head's own motion, and the swing of the case about the turning camera.
  const double max_move = limits_.max_speed_mm_s * dt + turn * before.norm() +
                          limits_.position_noise_fraction * before.norm() +
                          limits_.position_noise_mm;
  if ((after - before).norm() > max_move) return false;
  return model::rotation_angle_deg(T_cam_case, pose_) * kDegToRad <=
         turn + limits_.rotation_noise_deg * kDegToRad;
}

void MotionModel::accept(const Eigen::Matrix4d& T_cam_case, const ImageFootprint& footprint,
                         int64_t now_us) {
  pose_ = T_cam_case;
  footprint_ = footprint;
  t_us_ = now_us;
  has_previous_ = true;
}

}  // namespace ostd::tracking
