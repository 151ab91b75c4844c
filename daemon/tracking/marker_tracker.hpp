#pragma once
// Finds the case's square marker in a grey camera frame and computes its pose.
// Detection is OpenCV's ArUco module; the corners are then refined at full resolution
// (by default: straight lines fitted to the sub-pixel edge of the marker's black border,
// intersected), and the pose is solvePnP with SOLVEPNP_IPPE_SQUARE, the solver made for
// exactly this problem (four coplanar corners of a square of known side).
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <opencv2/aruco.hpp>

#include "daemon/config/config.hpp"
#include "daemon/model/camera.hpp"

namespace ostd::tracking {

struct TrackResult {
  bool detected = false;        // a marker of the case was found and its pose solved
  int marker_id = -1;           // the case marker the pose belongs to
  std::vector<int> marker_ids;  // every id of the dictionary seen in the searched image
  // Marker → camera, millimetres (p_cam = T_cam_marker p_marker). Identity when not
  // detected.
  Eigen::Matrix4d T_cam_marker = Eigen::Matrix4d::Identity();
  double reprojection_error_px = 0.0;  // RMS over the four corners
  int64_t detect_us = 0;               // time in detection + corner refinement
  int64_t refine_us = 0;               // the corner refinement's part of detect_us
  int64_t pose_us = 0;                 // time in solvePnP
  // The case marker's refined corners in pixels, ArUco order (top-left, top-right,
  // bottom-right, bottom-left of the marker); valid when detected.
  std::array<cv::Point2f, 4> corners{};
};

// How the four corners ArUco finds are refined before the pose is solved.
enum class CornerRefinement {
  kNone,       // ArUco's polygon vertices as found (CORNER_REFINE_NONE)
  kSubpix,     // cv::cornerSubPix on the four corners, window and stop criteria below
  kContour,    // ArUco's CORNER_REFINE_CONTOUR (lines fitted to the contour's pixels)
  kAprilTag,   // ArUco's CORNER_REFINE_APRILTAG
  kEdgeLines,  // lines fitted to the border's sub-pixel edge profiles, intersected
};
std::string_view to_string(CornerRefinement refinement);

struct TrackerOptions {
  // Chosen with the accuracy experiment (daemon/bench, `ostd bench accuracy`): on the
  // simulated 5.4 set-up edge lines have the smallest corner bias and depth error of
  // OpenCV's options and this one.
  CornerRefinement refinement = CornerRefinement::kEdgeLines;
  // kSubpix only; the defaults are OpenCV's DetectorParameters (half-window 5 px,
  // 30 iterations, stop when a corner moves less than 0.1 px). A window of 0 is sized
  // from the marker's cell instead (40 % of it), so it sees only the corner's own edges.
  int subpix_window_px = 5;
  int subpix_max_iterations = 30;
  double subpix_min_accuracy_px = 0.1;
  // Below 1: detect on an image reduced by this factor (the ArUco3 idea) and refine the
  // corners on the full image; kNone then returns the scaled-up coarse corners.
  double detect_scale = 1.0;
  // Search first in a window around the marker found in the previous frame, and the
  // whole frame only when it is not there. marker_ids then lists the ids seen in the
  // window.
  bool roi_search = false;
};

// Throws ostd::Error naming the value when `name` is not a predefined dictionary.
cv::Ptr<cv::aruco::Dictionary> dictionary_by_name(const std::string& name);

class MarkerTracker {
 public:
  MarkerTracker(const config::TrackingConfig& tracking, const model::Intrinsics& intrinsics,
                const model::Distortion& distortion, const TrackerOptions& options = {});

  // `gray` is CV_8UC1. Never throws for a frame without a marker: that is ordinary.
  TrackResult track(const cv::Mat& gray);

 private:
  double reprojection_rms(const Eigen::Matrix4d& T_cam_marker,
                          const std::vector<cv::Point2f>& image_points) const;
  // Runs ArUco on `gray` inside `roi`, corners and ids in full-image pixels.
  void detect(const cv::Mat& gray, const cv::Rect& roi);
  // Index in ids_ of the first case marker seen, or ids_.size().
  std::size_t find_case_marker() const;
  bool refine_edge_lines(const cv::Mat& gray, std::vector<cv::Point2f>& corners);
  // Ideal (undistorted) pixel ↔ the lens's pixel, for fitting straight lines.
  cv::Point2d undistort_pixel(const cv::Point2d& p) const;
  cv::Point2d distort_pixel(const cv::Point2d& p) const;

  config::TrackingConfig config_;
  TrackerOptions options_;
  cv::Ptr<cv::aruco::Dictionary> dictionary_;
  cv::Ptr<cv::aruco::DetectorParameters> parameters_;
  model::Intrinsics intrinsics_;
  model::Distortion distortion_model_;
  cv::Matx<double, 1, 5> distortion_;       // the same coefficients, for OpenCV
  std::vector<cv::Point3d> object_points_;  // the corners in IPPE_SQUARE's order
  int marker_cells_ = 0;                    // cells across the marker, border included
  std::optional<std::array<cv::Point2f, 4>> last_corners_;  // for roi_search
  // Reused between frames so that the steady state does not allocate per frame.
  cv::Mat reduced_;
  std::vector<std::vector<cv::Point2f>> corners_;
  std::vector<std::vector<cv::Point2f>> rejected_;
  std::vector<int> ids_;
  std::vector<cv::Point2f> refined_ = std::vector<cv::Point2f>(4);
  std::vector<cv::Point2d> edge_points_;
  std::vector<float> profile_;
  std::vector<cv::Point2d> distorted_ = std::vector<cv::Point2d>(4);  // normalised corners
  std::vector<cv::Point2d> normalized_;                               // and undistorted
  std::vector<cv::Mat> rvecs_;  // the two poses of the planar ambiguity
  std::vector<cv::Mat> tvecs_;
};

}  // namespace ostd::tracking
