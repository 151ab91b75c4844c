#pragma once
// Finds the case's square markers in a grey camera frame and computes the case's pose.
// Detection is OpenCV's ArUco module; the corners are then refined at full resolution
// (by default: straight lines fitted to the sub-pixel edge of the marker's black border,
// intersected; edge_refinement.hpp), and the pose is solvePnP with SOLVEPNP_IPPE_SQUARE,
// the solver made for exactly this problem (four coplanar corners of a square of known
// side), on the largest marker in view. With a rigid layout of several markers (the
// case's [[marker]] tables) both of its IPPE poses are refined over every corner seen.
//
// The previous frame is a hint that is checked, never a truth:
// - every pose is tested on this frame alone against the measured outlines, with the
//   frame's own edge noise (pose_check.hpp); a pose that fails is reported unverified
//   and must not be drawn as tracked;
// - the planar ambiguity (two poses that reproject alike) is settled by this frame when
//   its evidence is decisive, and by the frames before only while the motion model
//   (motion_model.hpp) says they show the same pose; after a jump, a gap or a loss the
//   evidence starts again;
// - a search window from the previous frame that yields a pose that fails is followed
//   by a search of the whole frame.
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/aruco.hpp>

#include "daemon/config/case.hpp"
#include "daemon/config/config.hpp"
#include "daemon/model/camera.hpp"
#include "daemon/tracking/edge_refinement.hpp"
#include "daemon/tracking/motion_model.hpp"
#include "daemon/tracking/pose_check.hpp"

namespace ostd::tracking {

struct TrackResult {
  bool detected = false;        // a marker of the case was found and its pose solved
  int marker_id = -1;           // the case marker the pose was solved from first
  int markers_used = 0;         // case markers whose corners the pose fits
  std::vector<int> marker_ids;  // every id of the dictionary seen in the searched image
  // The case frame (the frame the case's objects are placed in; without a layout, the
  // frame of the marker seen) → camera, millimetres: p_cam = T_cam_marker p_case.
  // Identity when not detected.
  Eigen::Matrix4d T_cam_marker = Eigen::Matrix4d::Identity();
  double reprojection_error_px = 0.0;  // RMS over the corners used
  // The pose explains the frame: its corners fit the measured outlines within what this
  // frame's edge noise allows (fit below). A pose that is not verified is a detection
  // that does not add up — a corner not refined, a misdetection — and is never drawn.
  bool verified = false;
  PoseFit fit;
  // The planar ambiguity was not settled: the two poses fit alike, differ by more than
  // a degree or two, and neither this frame nor the frames before it that show the same
  // pose tell which is right. The pose is a guess.
  bool ambiguous = false;
  // The chi-square of the planar ambiguity's other pose on this frame, when there are two
  // poses more than a degree or two apart; negative when there is one.
  double other_chi2 = -1;
  // The motion model found this frame a continuation of the previous one, so the
  // previous frames' evidence was used; false for the first frame and after a jump, a
  // gap or a loss, when the frame stood on its own. A pose filter should restart then.
  bool continued = false;
  int64_t detect_us = 0;  // time in detection + corner refinement
  int64_t refine_us = 0;  // the corner refinement's part of detect_us
  int64_t pose_us = 0;    // time in solvePnP and the pose check
  // The refined corners of marker_id in pixels, ArUco order (top-left, top-right,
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
  // corners on the full image; kNone then returns the scaled-up coarse corners. A frame
  // with no marker found so is searched again at full size.
  double detect_scale = 1.0;
  // Search first in a window around the marker found in the previous frame, and the
  // whole frame only when it is not there. marker_ids then lists the ids seen in the
  // window.
  bool roi_search = false;
  // ArUco's candidate search, one adaptive threshold with a window of this many pixels of
  // the full image (13 on a half-size image), cells darker than their surroundings by
  // this many grey levels, and quads whose perimeter is at least this fraction of the
  // searched image's larger side (0.08: a marker of 13 px on a whole 640×480 frame, far
  // smaller than the tests' smallest, 22 px at 1.2 m; the clutter's many small quads are
  // not looked at). Chosen on the independent frames (tests/tracking): they find the
  // marker wherever ArUco's defaults (three windows, contrast 7, 0.03) do, in every
  // condition tried (blur, noise σ 8, dim light, near, far, 640×480 and 1280×720), at a
  // third to a quarter of the cost on cluttered backgrounds.
  double threshold_window_px = 26;
  double threshold_contrast = 15;
  double min_perimeter_rate = 0.08;
  // Settle the planar ambiguity with the frames before this one when the motion model
  // says they show the same pose (false: every frame on its own, taking the pose that
  // fits best; for comparison in tests and benchmarks).
  bool temporal_disambiguation = true;
  PoseCheckOptions check;
  MotionLimits motion;
};

// The options the config asks for ([tracking] roi_search and detect_scale); the rest
// stay at their defaults.
TrackerOptions tracker_options(const config::TrackingConfig& tracking);

// Throws ostd::Error naming the value when `name` is not a predefined dictionary.
cv::Ptr<cv::aruco::Dictionary> dictionary_by_name(const std::string& name);

class MarkerTracker {
 public:
  // `layout` is the case's rigid marker layout; empty: the markers of
  // tracking.marker_ids, each of side tracking.marker_size_mm, are alternatives at the
  // case frame's origin and the first of the list in view carries the pose. Throws
  // ostd::Error naming a bad dictionary, option or layout marker.
  MarkerTracker(const config::TrackingConfig& tracking, const model::Intrinsics& intrinsics,
                const model::Distortion& distortion, const TrackerOptions& options = {},
                const std::vector<config::LayoutMarker>& layout = {});
  // The case and a second rigid body, the tool (its markers placed in the tool frame),
  // tracked in the same frames: one marker detection per frame feeds a pose of each,
  // each with its own check, ambiguity evidence, motion model and search window, so
  // either may be lost alone. Throws ostd::Error as above, and when a tool marker's id
  // is one of the case's.
  MarkerTracker(const config::TrackingConfig& tracking, const model::Intrinsics& intrinsics,
                const model::Distortion& distortion, const TrackerOptions& options,
                const std::vector<config::LayoutMarker>& layout,
                const std::vector<config::LayoutMarker>& tool);

  // `gray` is CV_8UC1, captured at t_capture_us (CLOCK_MONOTONIC microseconds): the
  // motion model judges from these times whether the previous frame is evidence for this
  // one. Never throws for a frame without a marker: that is ordinary. The case's result;
  // with a tool, the tool's of the same frame is tool_result() afterwards.
  TrackResult track(const cv::Mat& gray, int64_t t_capture_us);
  // Every body's result of one frame into `results` (resized to bodies()): the case's
  // first, then the tool's. T_cam_marker is then each body's frame → camera. detect_us
  // is each body's share: the one detection, plus its own corner refinement.
  void track_all(const cv::Mat& gray, int64_t t_capture_us, std::vector<TrackResult>& results);
  // The tool's result of the last track(); not detected when there is no tool.
  const TrackResult& tool_result() const { return tool_result_; }
  std::size_t bodies() const { return bodies_.size(); }
  bool has_tool() const { return bodies_.size() > 1; }
  // Forget the previous frames (pose, search window, ambiguity evidence), e.g. after a
  // pause.
  void reset();

 private:
  // A layout marker found in the frame.
  struct Seen {
    std::size_t layout_index = 0;
    std::size_t detection = 0;  // index in corners_/ids_
    std::array<cv::Point2f, 4> corners{};
    double perimeter_px = 0;
  };
  // The two branches of the planar ambiguity, followed over frames that continue each
  // other (see choose_branch()).
  struct Branch {
    Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();  // smoothed over frames
    double evidence = 0;  // its chi-square values summed with forgetting
  };
  // One rigid body (the case, or the tool) and what is followed of it from frame to frame.
  struct Body {
    Body(const MarkerTracker& tracker, std::vector<config::LayoutMarker> markers, bool rigid);
    // The layout, each marker's corners in the body frame (IPPE_SQUARE's order, which is
    // ArUco's) and in its own frame.
    std::vector<config::LayoutMarker> layout;
    bool rigid = false;  // false: the layout's markers are alternatives at one place
    std::vector<std::array<cv::Point3d, 4>> case_corners;
    std::vector<std::vector<cv::Point3d>> square_corners;
    std::vector<Eigen::Matrix4d> T_marker_case;
    EdgeRefiner edge_refiner;
    PoseChecker checker;
    MotionModel motion;
    std::array<Branch, 2> branches{};
    bool branches_valid = false;
    std::size_t current_branch = 0;  // the branch drawn last frame
    // The previous frame's corners, for roi_search.
    std::vector<cv::Point2f> last_corners;
    // Reused between frames so that the steady state does not allocate per frame.
    std::vector<Seen> seen;
    std::vector<EdgeMeasurement> edges;   // per layout marker, this frame's outline
    std::vector<cv::Point2d> distorted;   // normalised corners of every marker seen
    std::vector<cv::Point2d> normalized;  // and undistorted
    std::vector<cv::Point2d> marker_normalized = std::vector<cv::Point2d>(4);
    std::vector<cv::Point3d> joint_object;  // body-frame corners of every marker seen
    std::vector<cv::Mat> rvecs;             // the two poses of the planar ambiguity
    std::vector<cv::Mat> tvecs;
  };
  // Where a body stands in this frame's search.
  struct Attempt {
    bool found = false;
    bool solved = false;
  };

  // RMS in pixels of the corners of b.seen[first, last) under T_cam_case.
  double reprojection_rms(const Body& b, const Eigen::Matrix4d& T_cam_case, std::size_t first,
                          std::size_t last) const;
  // Runs ArUco on `gray` inside `roi` reduced by `scale`, corners and ids in full-image
  // pixels.
  void detect(const cv::Mat& gray, const cv::Rect& roi, double scale);
  // Fills b.seen with the layout markers among the detections (the first alternative
  // only, without a rigid layout); false when there is none.
  bool find_markers(Body& b);
  // Refines and measures b.seen's corners, then solves and checks the pose into `result`.
  // False when no pose could be solved.
  bool measure_and_solve(Body& b, const cv::Mat& gray, int64_t t_us, TrackResult& result);
  void refine(Body& b, const cv::Mat& gray, Seen& seen);
  // Normalised, undistorted image points of b.seen[i] into b.normalized[4i, 4i + 4).
  void normalize_seen(Body& b);
  bool solve(Body& b, int64_t t_us, TrackResult& result);
  // Chooses between two candidate poses of the planar ambiguity (fits[0] the better on
  // this frame), using the previous frames when `continued`. Returns the index chosen
  // and sets result.ambiguous.
  std::size_t choose_branch(Body& b, const std::array<Eigen::Matrix4d, 2>& candidates,
                            const std::array<PoseFit, 2>& fits, bool continued,
                            TrackResult& result);
  // Around the previous frame's corners of every body that has them.
  cv::Rect search_window(const cv::Mat& gray) const;
  // Finds body i among this detection's markers and solves its pose.
  void attempt(std::size_t i, const cv::Mat& gray, int64_t t_us, TrackResult& result, Attempt& a);
  // The result of body i once the frame's search is over.
  void finish(std::size_t i, const Attempt& a, TrackResult& result);

  config::TrackingConfig config_;
  TrackerOptions options_;
  cv::Ptr<cv::aruco::Dictionary> dictionary_;
  cv::Ptr<cv::aruco::DetectorParameters> parameters_;
  model::Intrinsics intrinsics_;
  model::Distortion distortion_model_;
  cv::Matx<double, 1, 5> distortion_;  // the same coefficients, for OpenCV
  int marker_cells_ = 0;               // cells across a marker, border included
  std::vector<Body> bodies_;           // the case's first
  int frames_since_full_search_ = 0;
  double last_scale_ = 1.0;  // the scale the markers were last found at
  int frames_lost_ = 0;      // frames in a row in which nothing was found
  // Reused between frames so that the steady state does not allocate per frame.
  cv::Mat reduced_;
  std::vector<std::vector<cv::Point2f>> corners_;
  std::vector<std::vector<cv::Point2f>> rejected_;
  std::vector<int> ids_;
  std::vector<cv::Point2f> refined_ = std::vector<cv::Point2f>(4);
  std::vector<cv::Point2f> window_corners_;
  std::vector<Attempt> attempts_;
  std::vector<TrackResult> results_;
  TrackResult tool_result_;
};

}  // namespace ostd::tracking
