#include "daemon/tracking/marker_tracker.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <utility>

#include <opencv2/calib3d.hpp>

#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"

namespace ostd::tracking {
namespace {

constexpr std::array<std::pair<const char*, cv::aruco::PREDEFINED_DICTIONARY_NAME>, 21>
    kDictionaries = {{
        {"DICT_4X4_50", cv::aruco::DICT_4X4_50},
        {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
        {"DICT_4X4_250", cv::aruco::DICT_4X4_250},
        {"DICT_4X4_1000", cv::aruco::DICT_4X4_1000},
        {"DICT_5X5_50", cv::aruco::DICT_5X5_50},
        {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
        {"DICT_5X5_250", cv::aruco::DICT_5X5_250},
        {"DICT_5X5_1000", cv::aruco::DICT_5X5_1000},
        {"DICT_6X6_50", cv::aruco::DICT_6X6_50},
        {"DICT_6X6_100", cv::aruco::DICT_6X6_100},
        {"DICT_6X6_250", cv::aruco::DICT_6X6_250},
        {"DICT_6X6_1000", cv::aruco::DICT_6X6_1000},
        {"DICT_7X7_50", cv::aruco::DICT_7X7_50},
        {"DICT_7X7_100", cv::aruco::DICT_7X7_100},
        {"DICT_7X7_250", cv::aruco::DICT_7X7_250},
        {"DICT_7X7_1000", cv::aruco::DICT_7X7_1000},
        {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL},
        {"DICT_APRILTAG_16h5", cv::aruco::DICT_APRILTAG_16h5},
        {"DICT_APRILTAG_25h9", cv::aruco::DICT_APRILTAG_25h9},
        {"DICT_APRILTAG_36h10", cv::aruco::DICT_APRILTAG_36h10},
        {"DICT_APRILTAG_36h11", cv::aruco::DICT_APRILTAG_36h11},
    }};

// SOLVEPNP_IPPE_SQUARE requires this order, which is also ArUco's corner order
// (top-left, top-right, bottom-right, bottom-left; marker y up, z towards the camera).
std::vector<cv::Point3d> square_corners(double side_mm) {
  const double h = side_mm / 2.0;
  return {{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
}

// A square found with sub-pixel corners reprojects within a fraction of a pixel; more
// than this means the solver, not the corners, went wrong.
constexpr double kMaxReprojectionPx = 1.0;

Eigen::Matrix4d to_transform(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Matx33d rotation;
  cv::Rodrigues(rvec, rotation);
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T(r, c) = rotation(r, c);
    T(r, 3) = tvec.at<double>(r);
  }
  return T;
}

}  // namespace

double MarkerTracker::reprojection_rms(const Eigen::Matrix4d& T_cam_marker,
                                       const std::vector<cv::Point2f>& image_points) const {
  double sum_sq = 0.0;
  for (std::size_t i = 0; i < 4; ++i) {
    const cv::Point3d& p = object_points_[i];
    const Eigen::Vector2d reprojected = model::project(intrinsics_, distortion_model_, T_cam_marker,
                                                       Eigen::Vector3d(p.x, p.y, p.z));
    const double dx = reprojected.x() - image_points[i].x;
    const double dy = reprojected.y() - image_points[i].y;
    sum_sq += dx * dx + dy * dy;
  }
  return std::sqrt(sum_sq / 4.0);  // NaN when a corner falls behind the camera
}

cv::Ptr<cv::aruco::Dictionary> dictionary_by_name(const std::string& name) {
  for (const auto& [known, id] : kDictionaries) {
    if (name == known) return cv::aruco::getPredefinedDictionary(id);
  }
  throw Error("tracking.dictionary: \"" + name +
              "\" is not an OpenCV ArUco predefined dictionary (e.g. DICT_4X4_50)");
}

MarkerTracker::MarkerTracker(const config::TrackingConfig& tracking,
                             const model::Intrinsics& intrinsics,
                             const model::Distortion& distortion)
    : config_(tracking),
      dictionary_(dictionary_by_name(tracking.dictionary)),
      parameters_(cv::aruco::DetectorParameters::create()),
      intrinsics_(intrinsics),
      distortion_model_(distortion),
      distortion_(distortion.k1, distortion.k2, distortion.p1, distortion.p2, distortion.k3),
      object_points_(square_corners(tracking.marker_size_mm)) {
  // Sub-pixel refinement on the corners' grey-level saddle: without it the pose
  // inherits whole-pixel corner error, which at 400 mm is about 0.8 mm per pixel.
  parameters_->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
}

TrackResult MarkerTracker::track(const cv::Mat& gray) {
  TrackResult result;
  const int64_t t0 = monotonic_us();
  cv::aruco::detectMarkers(gray, dictionary_, corners_, ids_, parameters_, rejected_);
  const int64_t t1 = monotonic_us();
  result.detect_us = t1 - t0;
  result.marker_ids = ids_;

  // The first id of the case's list that is in view carries the pose.
  std::size_t found = ids_.size();
  for (int wanted : config_.marker_ids) {
    const auto it = std::find(ids_.begin(), ids_.end(), wanted);
    if (it != ids_.end()) {
      found = static_cast<std::size_t>(it - ids_.begin());
      break;
    }
  }
  if (found == ids_.size()) return result;

  // OpenCV's undistortion and PnP read fx, fy, cx and cy only, but the paper's K has a
  // skew γ. So the corners are taken to normalised coordinates here, skew included, then
  // undistorted, and the pose is solved for an ideal camera (K = I, no distortion).
  const std::vector<cv::Point2f>& image_points = corners_[found];
  for (std::size_t i = 0; i < 4; ++i) {
    const double y = (image_points[i].y - intrinsics_.cy) / intrinsics_.fy;
    const double x = (image_points[i].x - intrinsics_.cx - intrinsics_.skew * y) / intrinsics_.fx;
    distorted_[i] = cv::Point2d(x, y);
  }
  cv::undistortPoints(distorted_, normalized_, cv::Matx33d::eye(), distortion_);

  // IPPE_SQUARE gives both poses of the planar ambiguity; the one that reprojects best
  // is taken. OpenCV 4.6's IPPE degenerates on an exactly fronto-parallel square (it
  // returns a rotation tens of degrees off with an error of pixels), which a synthetic
  // frame can produce; a residual no sub-pixel corner set can have then hands the
  // problem to SQPNP, a globally optimal solver that has no such case.
  cv::solvePnPGeneric(object_points_, normalized_, cv::Matx33d::eye(), cv::noArray(), rvecs_,
                      tvecs_, false, cv::SOLVEPNP_IPPE_SQUARE);
  double best_error = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < rvecs_.size(); ++i) {
    const Eigen::Matrix4d T = to_transform(rvecs_[i], tvecs_[i]);
    const double error = reprojection_rms(T, image_points);
    if (error < best_error) {
      best_error = error;
      result.T_cam_marker = T;
    }
  }
  if (!(best_error <= kMaxReprojectionPx)) {
    cv::Vec3d rvec;
    cv::Vec3d tvec;
    if (cv::solvePnP(object_points_, normalized_, cv::Matx33d::eye(), cv::noArray(), rvec, tvec,
                     false, cv::SOLVEPNP_SQPNP)) {
      result.T_cam_marker = to_transform(cv::Mat(rvec), cv::Mat(tvec));
      best_error = reprojection_rms(result.T_cam_marker, image_points);
    }
  }
  result.pose_us = monotonic_us() - t1;
  if (!(best_error <= kMaxReprojectionPx)) {
    result.T_cam_marker = Eigen::Matrix4d::Identity();
    return result;
  }
  result.reprojection_error_px = best_error;
  result.marker_id = ids_[found];
  result.detected = true;
  return result;
}

}  // namespace ostd::tracking
