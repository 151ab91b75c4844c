#include "daemon/tracking/marker_tracker.hpp"

#include <algorithm>
#include <array>
#include <cmath>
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

}  // namespace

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
      camera_matrix_(intrinsics.fx, intrinsics.skew, intrinsics.cx, 0, intrinsics.fy,
                     intrinsics.cy, 0, 0, 1),
      distortion_(distortion.k1, distortion.k2, distortion.p1, distortion.p2, distortion.k3) {
  // Sub-pixel refinement on the corners' grey-level saddle: without it the pose
  // inherits whole-pixel corner error, which at 400 mm is about 0.8 mm per pixel.
  parameters_->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
  const double h = tracking.marker_size_mm / 2.0;
  // SOLVEPNP_IPPE_SQUARE requires this order, which is also ArUco's corner order
  // (top-left, top-right, bottom-right, bottom-left; marker y up, z towards the camera).
  object_points_ = {{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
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

  cv::Vec3d rvec;
  cv::Vec3d tvec;
  const std::vector<cv::Point2f>& image_points = corners_[found];
  if (!cv::solvePnP(object_points_, image_points, camera_matrix_, distortion_, rvec, tvec, false,
                    cv::SOLVEPNP_IPPE_SQUARE)) {
    result.pose_us = monotonic_us() - t1;
    return result;
  }
  result.pose_us = monotonic_us() - t1;

  cv::Matx33d rotation;
  cv::Rodrigues(rvec, rotation);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) result.T_cam_marker(r, c) = rotation(r, c);
    result.T_cam_marker(r, 3) = tvec[r];
  }

  std::vector<cv::Point2d> reprojected;
  cv::projectPoints(object_points_, rvec, tvec, camera_matrix_, distortion_, reprojected);
  double sum_sq = 0.0;
  for (std::size_t i = 0; i < reprojected.size(); ++i) {
    const double dx = reprojected[i].x - image_points[i].x;
    const double dy = reprojected[i].y - image_points[i].y;
    sum_sq += dx * dx + dy * dy;
  }
  result.reprojection_error_px = std::sqrt(sum_sq / static_cast<double>(reprojected.size()));
  result.marker_id = ids_[found];
  result.detected = true;
  return result;
}

}  // namespace ostd::tracking
