#include "daemon/tracking/marker_tracker.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <utility>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/common/aruco_dictionary.hpp"
#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"
#include "daemon/model/transform.hpp"

namespace ostd::tracking {
namespace {

// SOLVEPNP_IPPE_SQUARE requires this order, which is also ArUco's corner order
// (top-left, top-right, bottom-right, bottom-left; marker y up, z towards the camera).
std::vector<cv::Point3d> square_corners_of(double side_mm) {
  const double h = side_mm / 2.0;
  return {{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
}

// A square found with sub-pixel corners reprojects within a fraction of a pixel; more
// than this means the solver, not the corners, went wrong.
constexpr double kMaxReprojectionPx = 1.0;

// The planar ambiguity (see choose_branch()). It matters only when the two poses'
// rotations are more than kAmbiguityAngleDeg apart: closer, either is right to that.
constexpr double kAmbiguityAngleDeg = 2.0;
// Chi-square is −2 log-likelihood, so a difference of kDecisiveChi2 between the two
// branches is odds of e^(kDecisiveChi2 / 2) to one (150:1): the pose is settled. The same
// threshold, on the evidence summed over frames, moves the drawn branch to the other one.
constexpr double kDecisiveChi2 = 10.0;
// Each frame's evidence fades by kBranchMemory per frame: about ten frames, a third of a
// second.
constexpr double kBranchMemory = 0.9;
// Weight of a frame's pose in its branch's smoothed rotation.
constexpr double kBranchFollow = 0.3;
// Frames between whole-frame searches while a rigid layout has markers out of sight.
constexpr int kFullSearchEvery = 15;
// While nothing is found on the reduced image, every this many frames the whole frame is
// also searched at full size, for a marker too small to decode reduced: a frame without
// a marker then costs what reacquisition costs, but for one in this many.
constexpr int kFullSizeSearchEvery = 4;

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

cv::aruco::CornerRefineMethod opencv_method(CornerRefinement refinement) {
  switch (refinement) {
    case CornerRefinement::kContour:
      return cv::aruco::CORNER_REFINE_CONTOUR;
    case CornerRefinement::kAprilTag:
      return cv::aruco::CORNER_REFINE_APRILTAG;
    default:
      // kSubpix and kEdgeLines refine the case marker's corners only, after detection.
      return cv::aruco::CORNER_REFINE_NONE;
  }
}

}  // namespace

std::string_view to_string(CornerRefinement refinement) {
  switch (refinement) {
    case CornerRefinement::kNone:
      return "none";
    case CornerRefinement::kSubpix:
      return "subpix";
    case CornerRefinement::kContour:
      return "contour";
    case CornerRefinement::kAprilTag:
      return "apriltag";
    case CornerRefinement::kEdgeLines:
      return "edge-lines";
  }
  return "unknown";
}

double MarkerTracker::reprojection_rms(const Body& b, const Eigen::Matrix4d& T_cam_case,
                                       std::size_t first, std::size_t last) const {
  double sum_sq = 0.0;
  for (std::size_t m = first; m < last; ++m) {
    const Seen& seen = b.seen[m];
    for (std::size_t i = 0; i < 4; ++i) {
      const cv::Point3d& p = b.case_corners[seen.layout_index][i];
      const Eigen::Vector2d reprojected = model::project(intrinsics_, distortion_model_, T_cam_case,
                                                         Eigen::Vector3d(p.x, p.y, p.z));
      const double dx = reprojected.x() - seen.corners[i].x;
      const double dy = reprojected.y() - seen.corners[i].y;
      sum_sq += dx * dx + dy * dy;
    }
  }
  return std::sqrt(sum_sq / (4.0 * static_cast<double>(last - first)));  // NaN behind the camera
}

cv::Ptr<cv::aruco::Dictionary> dictionary_by_name(const std::string& name) {
  return cv::aruco::getPredefinedDictionary(aruco_dictionary_id(name));
}

TrackerOptions tracker_options(const config::TrackingConfig& tracking) {
  TrackerOptions options;
  options.roi_search = tracking.roi_search;
  options.detect_scale = tracking.detect_scale;
  return options;
}

MarkerTracker::Body::Body(const MarkerTracker& t, std::vector<config::LayoutMarker> markers,
                          bool is_rigid)
    : layout(std::move(markers)),
      rigid(is_rigid),
      // Corners found on an image reduced by s are good to about 1/s − 1 pixels more than
      // at full size.
      edge_refiner(PixelLens(t.intrinsics_, t.distortion_model_), t.marker_cells_,
                   t.options_.detect_scale > 0 ? 1.5 * (1.0 / t.options_.detect_scale - 1.0) : 0.0),
      checker(t.intrinsics_, t.options_.check, is_rigid ? layout.size() : 1),
      motion(t.options_.motion, 0.5 * (t.intrinsics_.fx + t.intrinsics_.fy)) {
  const int dictionary_size = t.dictionary_->bytesList.rows;
  for (std::size_t m = 0; m < layout.size(); ++m) {
    const config::LayoutMarker& marker = layout[m];
    const std::string name =
        "marker " + std::to_string(marker.id) + " (layout entry " + std::to_string(m + 1) + ")";
    if (marker.id < 0 || marker.id >= dictionary_size) {
      throw Error("tracking: " + name + " is not in " + t.config_.dictionary + " (ids 0.." +
                  std::to_string(dictionary_size - 1) + ")");
    }
    if (!(marker.size_mm > 0)) throw Error("tracking: " + name + " needs a positive size_mm");
    Eigen::Matrix4d T_case_marker;
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) T_case_marker(r, c) = marker.T_case_marker[r * 4 + c];
    }
    square_corners.push_back(square_corners_of(marker.size_mm));
    std::array<cv::Point3d, 4> in_case;
    for (std::size_t i = 0; i < 4; ++i) {
      const cv::Point3d& p = square_corners.back()[i];
      const Eigen::Vector4d q = T_case_marker * Eigen::Vector4d(p.x, p.y, p.z, 1.0);
      in_case[i] = cv::Point3d(q.x(), q.y(), q.z());
    }
    case_corners.push_back(in_case);
    T_marker_case.push_back(T_case_marker.inverse());
  }
  if (layout.empty()) throw Error("tracking: no marker ids");
  // Sized once for the whole layout, so that the steady state does not allocate.
  seen.reserve(layout.size());
  distorted.reserve(4 * layout.size());
  normalized.reserve(4 * layout.size());
  joint_object.reserve(4 * layout.size());
  last_corners.reserve(4 * layout.size());
  edges.resize(layout.size());
}

MarkerTracker::MarkerTracker(const config::TrackingConfig& tracking,
                             const model::Intrinsics& intrinsics,
                             const model::Distortion& distortion, const TrackerOptions& options,
                             const std::vector<config::LayoutMarker>& layout)
    : MarkerTracker(tracking, intrinsics, distortion, options, layout, {}) {}

MarkerTracker::MarkerTracker(const config::TrackingConfig& tracking,
                             const model::Intrinsics& intrinsics,
                             const model::Distortion& distortion, const TrackerOptions& options,
                             const std::vector<config::LayoutMarker>& layout,
                             const std::vector<config::LayoutMarker>& tool)
    : config_(tracking),
      options_(options),
      dictionary_(dictionary_by_name(tracking.dictionary)),
      parameters_(cv::aruco::DetectorParameters::create()),
      intrinsics_(intrinsics),
      distortion_model_(distortion),
      distortion_(distortion.k1, distortion.k2, distortion.p1, distortion.p2, distortion.k3),
      marker_cells_(dictionary_->markerSize + 2) {
  // Without sub-pixel corners the pose inherits whole-pixel corner error, which at
  // 400 mm is about 0.8 mm per pixel; see TrackerOptions for the methods.
  parameters_->cornerRefinementMethod = opencv_method(options_.refinement);
  parameters_->cornerRefinementWinSize = std::max(1, options_.subpix_window_px);
  parameters_->cornerRefinementMaxIterations = options_.subpix_max_iterations;
  parameters_->cornerRefinementMinAccuracy = options_.subpix_min_accuracy_px;
  // One adaptive threshold instead of ArUco's three (windows 3, 13 and 23), a higher
  // contrast for it and no quads too small to decode: on cluttered photographs every pass
  // finds hundreds of candidate contours, and tracing and simplifying them is most of the
  // cost. See TrackerOptions for the values and how they were chosen; the window is set per
  // detection, for the scale of the image it runs on.
  parameters_->adaptiveThreshConstant = options_.threshold_contrast;
  parameters_->minMarkerPerimeterRate = options_.min_perimeter_rate;
  if (!(options_.detect_scale > 0.0 && options_.detect_scale <= 1.0)) {
    throw Error("tracking: detect_scale " + std::to_string(options_.detect_scale) +
                " must be greater than 0 and at most 1");
  }
  std::vector<config::LayoutMarker> markers = layout;
  if (layout.empty()) {
    for (int id : tracking.marker_ids) {
      config::LayoutMarker marker;
      marker.id = id;
      marker.size_mm = tracking.marker_size_mm;
      markers.push_back(marker);
    }
  }
  for (const config::LayoutMarker& t : tool) {
    for (const config::LayoutMarker& c : markers) {
      if (t.id == c.id) {
        throw Error("tracking: the tool's marker " + std::to_string(t.id) +
                    " is also one of the case's; give the tool markers of its own");
      }
    }
  }
  bodies_.reserve(tool.empty() ? 1 : 2);
  bodies_.emplace_back(*this, std::move(markers), !layout.empty());
  if (!tool.empty()) bodies_.emplace_back(*this, tool, true);
  attempts_.resize(bodies_.size());
  results_.resize(bodies_.size());
  std::size_t corners = 0;
  for (const Body& b : bodies_) corners += 4 * b.layout.size();
  window_corners_.reserve(corners);
}

void MarkerTracker::reset() {
  for (Body& b : bodies_) {
    b.branches_valid = false;
    b.last_corners.clear();
    b.motion.reset();
  }
}

void MarkerTracker::detect(const cv::Mat& gray, const cv::Rect& roi, double s) {
  const cv::Mat view = gray(roi);
  const int window =
      2 * std::max(1, static_cast<int>(std::lround(0.5 * options_.threshold_window_px * s))) + 1;
  parameters_->adaptiveThreshWinSizeMin = window;
  parameters_->adaptiveThreshWinSizeMax = window;
  if (s < 1.0) {
    cv::resize(view, reduced_, cv::Size(), s, s, cv::INTER_AREA);
    cv::aruco::detectMarkers(reduced_, dictionary_, corners_, ids_, parameters_, rejected_);
  } else {
    cv::aruco::detectMarkers(view, dictionary_, corners_, ids_, parameters_, rejected_);
  }
  // Pixel centres are integer coordinates, so reduced pixel i covers full pixels
  // [i/s − 0.5, (i+1)/s − 0.5): its centre is at (i + 0.5)/s − 0.5.
  for (std::vector<cv::Point2f>& marker : corners_) {
    for (cv::Point2f& p : marker) {
      p.x = static_cast<float>((p.x + 0.5) / s - 0.5 + roi.x);
      p.y = static_cast<float>((p.y + 0.5) / s - 0.5 + roi.y);
    }
  }
}

bool MarkerTracker::find_markers(Body& b) {
  b.seen.clear();
  for (std::size_t m = 0; m < b.layout.size(); ++m) {
    const auto it = std::find(ids_.begin(), ids_.end(), b.layout[m].id);
    if (it == ids_.end()) continue;
    Seen seen;
    seen.layout_index = m;
    seen.detection = static_cast<std::size_t>(it - ids_.begin());
    b.seen.push_back(seen);
    // Alternatives: the first of the list in view carries the pose.
    if (!b.rigid) break;
  }
  return !b.seen.empty();
}

void MarkerTracker::refine(Body& b, const cv::Mat& gray, Seen& seen) {
  EdgeMeasurement& edges = b.edges[seen.layout_index];
  if (options_.refinement == CornerRefinement::kEdgeLines &&
      b.edge_refiner.refine(gray, seen.corners, edges)) {
    return;
  }
  std::copy(seen.corners.begin(), seen.corners.end(), refined_.begin());
  const auto subpix = [&](int window_px) {
    const double side = std::hypot(refined_[1].x - refined_[0].x, refined_[1].y - refined_[0].y);
    const int w = window_px > 0
                      ? window_px
                      : std::max(2, static_cast<int>(std::lround(0.4 * side / marker_cells_)));
    cv::cornerSubPix(
        gray, refined_, cv::Size(w, w), cv::Size(-1, -1),
        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                         options_.subpix_max_iterations, options_.subpix_min_accuracy_px));
  };
  if (options_.refinement == CornerRefinement::kSubpix) {
    subpix(options_.subpix_window_px);
  } else if (options_.refinement == CornerRefinement::kEdgeLines) {
    // At the image border or with a torn edge there are too few profiles; the
    // corner-window method needs less of the edge.
    subpix(0);
  }
  std::copy(refined_.begin(), refined_.end(), seen.corners.begin());
  // Corners refined another way are checked against the outline measured along them.
  b.edge_refiner.measure(gray, seen.corners, edges);
}

void MarkerTracker::normalize_seen(Body& b) {
  // OpenCV's undistortion and PnP read fx, fy, cx and cy only, but the paper's K has a
  // skew γ. So the corners are taken to normalised coordinates here, skew included, then
  // undistorted, and the pose is solved for an ideal camera (K = I, no distortion).
  b.distorted.clear();
  for (const Seen& seen : b.seen) {
    for (const cv::Point2f& p : seen.corners) {
      const double y = (p.y - intrinsics_.cy) / intrinsics_.fy;
      const double x = (p.x - intrinsics_.cx - intrinsics_.skew * y) / intrinsics_.fx;
      b.distorted.emplace_back(x, y);
    }
  }
  cv::undistortPoints(b.distorted, b.normalized, cv::Matx33d::eye(), distortion_);
}

bool MarkerTracker::solve(Body& b, int64_t t_us, TrackResult& result) {
  // The largest marker in view has the best-measured corners; its two IPPE poses seed
  // the solution.
  std::size_t primary = 0;
  for (std::size_t m = 1; m < b.seen.size(); ++m) {
    if (b.seen[m].perimeter_px > b.seen[primary].perimeter_px) primary = m;
  }
  std::swap(b.seen[0], b.seen[primary]);
  normalize_seen(b);
  const Seen& first = b.seen[0];
  const Eigen::Matrix4d& T_marker_case = b.T_marker_case[first.layout_index];
  std::copy(b.normalized.begin(), b.normalized.begin() + 4, b.marker_normalized.begin());

  // Up to two candidate poses of the case, each with its RMS over the corners it fits.
  std::array<Eigen::Matrix4d, 2> candidates;
  std::array<double, 2> errors{};
  std::size_t count = 0;
  cv::solvePnPGeneric(b.square_corners[first.layout_index], b.marker_normalized, cv::Matx33d::eye(),
                      cv::noArray(), b.rvecs, b.tvecs, false, cv::SOLVEPNP_IPPE_SQUARE);
  for (std::size_t i = 0; i < b.rvecs.size() && count < 2; ++i) {
    candidates[count] = to_transform(b.rvecs[i], b.tvecs[i]) * T_marker_case;
    errors[count] = reprojection_rms(b, candidates[count], 0, 1);
    if (errors[count] <= kMaxReprojectionPx) ++count;
  }
  if (count == 0) {
    // OpenCV 4.6's IPPE degenerates on an exactly fronto-parallel square (it returns a
    // rotation tens of degrees off with an error of pixels), which a synthetic frame can
    // produce; a residual no sub-pixel corner set can have hands the problem to SQPNP, a
    // globally optimal solver that has no such case.
    cv::Vec3d rvec;
    cv::Vec3d tvec;
    if (cv::solvePnP(b.square_corners[first.layout_index], b.marker_normalized, cv::Matx33d::eye(),
                     cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_SQPNP)) {
      candidates[0] = to_transform(cv::Mat(rvec), cv::Mat(tvec)) * T_marker_case;
      errors[0] = reprojection_rms(b, candidates[0], 0, 1);
      if (errors[0] <= kMaxReprojectionPx) count = 1;
    }
  }
  if (count == 0) return false;

  // With more markers in view, each candidate is refined over all their corners; a
  // marker that does not fit (misdetected, or knocked off the model) leaves the solution
  // to the primary marker alone.
  std::size_t used = 1;
  if (b.seen.size() > 1) {
    b.joint_object.clear();
    for (const Seen& seen : b.seen) {
      const std::array<cv::Point3d, 4>& c = b.case_corners[seen.layout_index];
      b.joint_object.insert(b.joint_object.end(), c.begin(), c.end());
    }
    std::array<Eigen::Matrix4d, 2> joint;
    std::array<double, 2> joint_errors{};
    bool all_fit = true;
    for (std::size_t k = 0; k < count; ++k) {
      cv::Matx33d rotation;
      cv::Vec3d tvec;
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) rotation(r, c) = candidates[k](r, c);
        tvec[r] = candidates[k](r, 3);
      }
      cv::Vec3d rvec;
      cv::Rodrigues(rotation, rvec);
      cv::solvePnPRefineLM(b.joint_object, b.normalized, cv::Matx33d::eye(), cv::noArray(), rvec,
                           tvec);
      joint[k] = to_transform(cv::Mat(rvec), cv::Mat(tvec));
      joint_errors[k] = reprojection_rms(b, joint[k], 0, b.seen.size());
      all_fit = all_fit && joint_errors[k] <= kMaxReprojectionPx;
    }
    if (all_fit || joint_errors[0] <= kMaxReprojectionPx) {
      if (!all_fit) count = 1;
      candidates = joint;
      errors = joint_errors;
      used = b.seen.size();
    }
  }
  if (used < b.seen.size()) b.seen.resize(used);

  // Each candidate tested against the outlines this frame measured, on its own.
  b.checker.clear();
  for (const Seen& seen : b.seen) {
    b.checker.add(b.edges[seen.layout_index], b.case_corners[seen.layout_index]);
  }
  b.checker.prepare();
  std::array<PoseFit, 2> fits;
  for (std::size_t k = 0; k < count; ++k) fits[k] = b.checker.fit(candidates[k]);
  if (count == 2 && fits[1].chi2 < fits[0].chi2) {
    std::swap(candidates[0], candidates[1]);
    std::swap(errors[0], errors[1]);
    std::swap(fits[0], fits[1]);
  }

  // Does this frame continue the previous one? Its marker where the fastest head could
  // have moved it, and a pose of it that the previous pose could have become.
  ImageFootprint footprint;
  for (const cv::Point2f& c : b.seen[0].corners)
    footprint.centre += 0.25 * Eigen::Vector2d(c.x, c.y);
  footprint.side_px = 0.25 * b.seen[0].perimeter_px;
  footprint.marker = static_cast<int>(b.seen[0].layout_index);
  bool continued = options_.temporal_disambiguation && b.motion.image_continues(footprint, t_us);
  if (continued) {
    bool any = false;
    for (std::size_t k = 0; k < count; ++k)
      any = any || b.motion.pose_continues(candidates[k], t_us);
    continued = any;
  }
  if (!continued) b.branches_valid = false;

  std::size_t chosen = 0;
  const bool two_branches =
      count == 2 && model::rotation_angle_deg(candidates[0], candidates[1]) > kAmbiguityAngleDeg;
  if (two_branches) {
    chosen = choose_branch(b, candidates, fits, continued, result);
    result.other_chi2 = fits[1 - chosen].chi2;
  } else {
    // One pose, or two that are the same to within a degree or two: nothing to settle.
    b.branches_valid = false;
  }
  result.T_cam_marker = candidates[chosen];
  result.reprojection_error_px = errors[chosen];
  result.fit = fits[chosen];
  result.verified = fits[chosen].passed();
  result.continued = continued;
  result.markers_used = static_cast<int>(used);
  if (result.verified) {
    b.motion.accept(result.T_cam_marker, footprint, t_us);
  } else {
    // A pose that does not explain its frame is no evidence for the next one.
    b.motion.reset();
    b.branches_valid = false;
  }
  return true;
}

// The planar ambiguity: two poses, mirror images about the line of sight, that fit alike
// when the markers are small or seen square-on. The chi-square of each against the
// frame's outlines is −2 log of its likelihood, so their difference is the frame's
// evidence for one over the other. When it is decisive the frame settles the pose on its
// own. When it is not, frames that show the same pose add up their evidence (a sequential
// test): the two branches are followed from frame to frame, each frame's poses matched to
// them by rotation, and each branch sums its chi-square values with forgetting. The branch
// drawn changes only when the other's sum is decisively smaller, so the pose neither flips
// with the noise of one frame nor stays on a wrong branch once the frames say otherwise.
// Frames that do not continue each other share no evidence.
std::size_t MarkerTracker::choose_branch(Body& b, const std::array<Eigen::Matrix4d, 2>& candidates,
                                         const std::array<PoseFit, 2>& fits, bool continued,
                                         TrackResult& result) {
  // Poses that fail the check carry no likelihood worth comparing: the other one wins.
  if (!fits[1].passed()) {
    b.branches_valid = false;
    result.ambiguous = false;
    return 0;
  }
  const double frame_evidence = fits[1].chi2 - fits[0].chi2;  // ≥ 0: candidate 0 fits better
  if (!continued || !b.branches_valid) {
    for (std::size_t k = 0; k < 2; ++k) {
      b.branches[k].rotation = Eigen::Quaterniond(candidates[k].topLeftCorner<3, 3>());
      b.branches[k].evidence = fits[k].chi2;
    }
    b.branches_valid = true;
    b.current_branch = 0;
    result.ambiguous = frame_evidence < kDecisiveChi2;
    return 0;
  }
  std::array<std::size_t, 2> branch_of = {0, 1};  // candidate k follows branch_of[k]
  const auto angle = [&](std::size_t k, std::size_t which) {
    const Eigen::Quaterniond q(candidates[k].topLeftCorner<3, 3>());
    return b.branches[which].rotation.angularDistance(q);
  };
  if (angle(0, 1) + angle(1, 0) < angle(0, 0) + angle(1, 1)) branch_of = {1, 0};
  for (std::size_t k = 0; k < 2; ++k) {
    Branch& branch = b.branches[branch_of[k]];
    branch.evidence = kBranchMemory * branch.evidence + fits[k].chi2;
    // The branch's rotation follows its poses smoothed, so that matching the next frame's
    // poses to the branches is not thrown by one frame's noise.
    const Eigen::Quaterniond q(candidates[k].topLeftCorner<3, 3>());
    branch.rotation = branch.rotation.slerp(kBranchFollow, q);
  }
  const std::size_t other = 1 - b.current_branch;
  // The frame decides when it is decisive on its own; the frames together when their
  // sum is.
  if (branch_of[0] == other && frame_evidence >= kDecisiveChi2) b.current_branch = other;
  if (b.branches[other].evidence + kDecisiveChi2 <= b.branches[b.current_branch].evidence) {
    b.current_branch = other;
  }
  const double settled = std::abs(b.branches[0].evidence - b.branches[1].evidence);
  result.ambiguous = settled < kDecisiveChi2 && frame_evidence < kDecisiveChi2;
  return branch_of[0] == b.current_branch ? 0 : 1;
}

bool MarkerTracker::measure_and_solve(Body& b, const cv::Mat& gray, int64_t t_us,
                                      TrackResult& result) {
  const int64_t t_refine = monotonic_us();
  for (Seen& seen : b.seen) {
    const std::vector<cv::Point2f>& detected = corners_[seen.detection];
    std::copy(detected.begin(), detected.end(), seen.corners.begin());
    refine(b, gray, seen);
    seen.perimeter_px = 0;
    for (std::size_t i = 0; i < 4; ++i) {
      const cv::Point2f d = seen.corners[(i + 1) % 4] - seen.corners[i];
      seen.perimeter_px += std::hypot(d.x, d.y);
    }
  }
  const int64_t t_solve = monotonic_us();
  result.refine_us += t_solve - t_refine;
  const bool solved = solve(b, t_us, result);
  result.pose_us += monotonic_us() - t_solve;
  return solved;
}

cv::Rect MarkerTracker::search_window(const cv::Mat& gray) const {
  // The markers move a few pixels between frames at the head's speeds; half a side of
  // margin also keeps the white quiet zone, which ArUco needs, in the window. With two
  // bodies in view the window holds both.
  cv::Point2f lo = window_corners_.front(), hi = lo;
  for (const cv::Point2f& p : window_corners_) {
    lo = cv::Point2f(std::min(lo.x, p.x), std::min(lo.y, p.y));
    hi = cv::Point2f(std::max(hi.x, p.x), std::max(hi.y, p.y));
  }
  const cv::Rect2f box(lo, hi);
  double largest_side = 0;
  for (std::size_t i = 0; i + 3 < window_corners_.size(); i += 4) {
    largest_side =
        std::max<double>(largest_side, std::hypot(window_corners_[i + 1].x - window_corners_[i].x,
                                                  window_corners_[i + 1].y - window_corners_[i].y));
  }
  const auto margin = static_cast<float>(std::max(16.0, 0.5 * largest_side));
  return cv::Rect(cv::Point(static_cast<int>(box.x - margin), static_cast<int>(box.y - margin)),
                  cv::Point(static_cast<int>(box.br().x + margin) + 1,
                            static_cast<int>(box.br().y + margin) + 1)) &
         cv::Rect(0, 0, gray.cols, gray.rows);
}

void MarkerTracker::attempt(std::size_t i, const cv::Mat& gray, int64_t t_us, TrackResult& result,
                            Attempt& a) {
  Body& b = bodies_[i];
  a.found = find_markers(b);
  a.solved = a.found && measure_and_solve(b, gray, t_us, result);
}

void MarkerTracker::finish(std::size_t i, const Attempt& a, TrackResult& result) {
  Body& b = bodies_[i];
  result.marker_ids = ids_;
  if (!a.found || !a.solved) {
    result.T_cam_marker = Eigen::Matrix4d::Identity();
    result.reprojection_error_px = 0;
    result.markers_used = 0;
    result.ambiguous = false;
    result.verified = false;
    result.fit = {};
    result.continued = false;
    // The search window is gone with the marker; the motion model and the ambiguity's
    // evidence stay, so that a marker covered for a moment continues where it was.
    b.last_corners.clear();
    return;
  }
  std::copy(b.seen[0].corners.begin(), b.seen[0].corners.end(), result.corners.begin());
  result.marker_id = b.layout[b.seen[0].layout_index].id;
  result.detected = true;
  b.last_corners.clear();
  if (result.verified) {
    for (const Seen& seen : b.seen) {
      b.last_corners.insert(b.last_corners.end(), seen.corners.begin(), seen.corners.end());
    }
  }
}

void MarkerTracker::track_all(const cv::Mat& gray, int64_t t_us,
                              std::vector<TrackResult>& results) {
  const std::size_t n = bodies_.size();
  results.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    results[i] = TrackResult{};
    attempts_[i] = Attempt{};
  }
  const int64_t t0 = monotonic_us();
  const cv::Rect full(0, 0, gray.cols, gray.rows);
  // A body with markers out of sight (a rigid layout partly hidden, or a body lost while
  // another is tracked) has the whole frame searched now and then, so that a marker
  // coming back into view joins the solution.
  bool partly_lost = false;
  window_corners_.clear();
  for (const Body& b : bodies_) {
    partly_lost =
        partly_lost || ((b.rigid || n > 1) && b.last_corners.size() < 4 * b.layout.size());
    window_corners_.insert(window_corners_.end(), b.last_corners.begin(), b.last_corners.end());
  }
  const bool due_full_search = partly_lost && ++frames_since_full_search_ >= kFullSearchEvery;
  bool windowed = false;  // the window was searched and every body followed in it checks out
  if (options_.roi_search && !window_corners_.empty() && !due_full_search) {
    const cv::Rect window = search_window(gray);
    if (window.width >= 32 && window.height >= 32) {
      // At the scale the markers were last found at: a small one was found at full size.
      detect(gray, window, last_scale_);
      windowed = true;
      for (std::size_t i = 0; i < n; ++i) {
        Attempt& a = attempts_[i];
        attempt(i, gray, t_us, results[i], a);
        // The window is the past's guess; when what it holds does not check out for a
        // body that was followed, the whole frame decides.
        if (a.found && !(a.solved && results[i].verified)) {
          a = Attempt{};
          windowed = false;
        } else if (!a.found && !bodies_[i].last_corners.empty()) {
          windowed = false;
        }
      }
    }
  }
  if (!windowed) {
    frames_since_full_search_ = 0;
    last_scale_ = options_.detect_scale;
    detect(gray, full, last_scale_);
    bool any = false;
    for (std::size_t i = 0; i < n; ++i) {
      if (attempts_[i].solved) continue;  // solved and checked in the window already
      const TrackResult kept_timing = results[i];
      results[i] = TrackResult{};
      results[i].refine_us = kept_timing.refine_us;
      results[i].pose_us = kept_timing.pose_us;
      attempts_[i].found = find_markers(bodies_[i]);
      any = any || attempts_[i].found;
    }
    // A marker far away may be too small to decode in the reduced image; the whole frame
    // at full size costs several times more, so it is searched so now and then while
    // nothing is tracked.
    if (!any && options_.detect_scale < 1.0 && ++frames_lost_ % kFullSizeSearchEvery == 1) {
      last_scale_ = 1.0;
      detect(gray, full, last_scale_);
      for (std::size_t i = 0; i < n; ++i) {
        if (!attempts_[i].solved) attempts_[i].found = find_markers(bodies_[i]);
      }
    }
    for (std::size_t i = 0; i < n; ++i) {
      Attempt& a = attempts_[i];
      if (a.found && !a.solved) a.solved = measure_and_solve(bodies_[i], gray, t_us, results[i]);
    }
  }
  bool found_any = false;
  int64_t own_us = 0;
  for (std::size_t i = 0; i < n; ++i) {
    found_any = found_any || attempts_[i].found;
    own_us += results[i].pose_us + results[i].refine_us;
  }
  if (found_any) frames_lost_ = 0;
  const int64_t shared_us = monotonic_us() - t0 - own_us;
  for (std::size_t i = 0; i < n; ++i) {
    results[i].detect_us = shared_us + results[i].refine_us;
    finish(i, attempts_[i], results[i]);
  }
}

TrackResult MarkerTracker::track(const cv::Mat& gray, int64_t t_us) {
  track_all(gray, t_us, results_);
  if (results_.size() > 1) {
    tool_result_ = results_[1];
  }
  return results_[0];
}

}  // namespace ostd::tracking
