#pragma once
// Finds the case's square marker in a grey camera frame and computes its pose.
// Detection is OpenCV's ArUco module with sub-pixel corner refinement; the pose is
// solvePnP with SOLVEPNP_IPPE_SQUARE, the solver made for exactly this problem (four
// coplanar corners of a square of known side).
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/aruco.hpp>

#include "daemon/config/config.hpp"
#include "daemon/model/camera.hpp"

namespace ostd::tracking {

struct TrackResult {
  bool detected = false;        // a marker of the case was found and its pose solved
  int marker_id = -1;           // the case marker the pose belongs to
  std::vector<int> marker_ids;  // every id of the dictionary seen in the frame
  // Marker → camera, millimetres (p_cam = T_cam_marker p_marker). Identity when not
  // detected.
  Eigen::Matrix4d T_cam_marker = Eigen::Matrix4d::Identity();
  double reprojection_error_px = 0.0;  // RMS over the four corners
  int64_t detect_us = 0;               // time in detection + corner refinement
  int64_t pose_us = 0;                 // time in solvePnP
};

// Throws ostd::Error naming the value when `name` is not a predefined dictionary.
cv::Ptr<cv::aruco::Dictionary> dictionary_by_name(const std::string& name);

class MarkerTracker {
 public:
  MarkerTracker(const config::TrackingConfig& tracking, const model::Intrinsics& intrinsics,
                const model::Distortion& distortion);

  // `gray` is CV_8UC1. Never throws for a frame without a marker: that is ordinary.
  TrackResult track(const cv::Mat& gray);

 private:
  double reprojection_rms(const Eigen::Matrix4d& T_cam_marker,
                          const std::vector<cv::Point2f>& image_points) const;

  config::TrackingConfig config_;
  cv::Ptr<cv::aruco::Dictionary> dictionary_;
  cv::Ptr<cv::aruco::DetectorParameters> parameters_;
  model::Intrinsics intrinsics_;
  model::Distortion distortion_model_;
  cv::Matx<double, 1, 5> distortion_;       // the same coefficients, for OpenCV
  std::vector<cv::Point3d> object_points_;  // the corners in IPPE_SQUARE's order
  // Reused between frames so that the steady state does not allocate per frame.
  std::vector<std::vector<cv::Point2f>> corners_;
  std::vector<std::vector<cv::Point2f>> rejected_;
  std::vector<int> ids_;
  std::vector<cv::Point2d> distorted_ = std::vector<cv::Point2d>(4);  // normalised corners
  std::vector<cv::Point2d> normalized_;                               // and undistorted
  std::vector<cv::Mat> rvecs_;  // the two poses of the planar ambiguity
  std::vector<cv::Mat> tvecs_;
};

}  // namespace ostd::tracking
