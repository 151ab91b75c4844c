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

namespace ostd::tracking {
namespace {

// SOLVEPNP_IPPE_SQUARE requires this order, which is also ArUco's corner order
// (top-left, top-right, bottom-right, bottom-left; marker y up, z towards the camera).
std::vector<cv::Point3d> square_corners(double side_mm) {
  const double h = side_mm / 2.0;
  return {{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
}

// A square found with sub-pixel corners reprojects within a fraction of a pixel; more
// than this means the solver, not the corners, went wrong.
constexpr double kMaxReprojectionPx = 1.0;

// The planar ambiguity (see solve()). It matters only when the two poses' rotations are
// more than kAmbiguityAngleDeg apart (square-on they are mirror tilts of a few tenths of
// a degree). The pose is still ambiguous while the losing branch's summed squared
// residuals are under kAmbiguityRatio times the winner's plus kAlikeScore px²; without
// temporal disambiguation, while the second pose's RMS is within kAmbiguityRatio of the
// best or under kAlikePx, the level of corner noise. Each frame's evidence fades by
// kBranchMemory per frame: about ten frames, a third of a second.
constexpr double kAmbiguityAngleDeg = 3.0;
constexpr double kAmbiguityRatio = 2.0;
constexpr double kAlikePx = 0.5;
constexpr double kAlikeScore = 0.05;
constexpr double kBranchMemory = 0.9;
// Two sums of ~10 frames' squared residuals of the same noise differ by more than 3×
// in well under 1 % of cases (an F(20, 20) ratio), a wrong branch at a real tilt by far
// more.
constexpr double kSwitchRatio = 3.0;
// Weight of a frame's pose in its branch's smoothed rotation.
constexpr double kBranchFollow = 0.3;
// Frames between whole-frame searches while a rigid layout has markers out of sight.
constexpr int kFullSearchEvery = 15;

double rotation_angle_deg(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  const Eigen::Matrix3d d = a.topLeftCorner<3, 3>().transpose() * b.topLeftCorner<3, 3>();
  const double c = std::clamp((d.trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * 180.0 / std::numbers::pi;
}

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

// Edge profiles for kEdgeLines: samples every kProfileStepPx across the edge, at most
// kMaxProfiles per edge, and a profile whose two sides differ by less than
// kMinContrast grey levels is not an edge of the marker.
constexpr double kProfileStepPx = 0.5;
constexpr int kMaxProfiles = 64;
constexpr double kMinContrast = 12.0;
// Two passes: the first centres the profiles on the coarse corners' lines (up to a few
// pixels off after reduced-image detection), the second on the refined ones.
constexpr int kEdgePasses = 2;

// Bilinear grey level at (x, y); the caller keeps (x, y) at least one pixel inside.
float bilinear(const cv::Mat& gray, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x));
  const int y0 = static_cast<int>(std::floor(y));
  const float fx = static_cast<float>(x - x0);
  const float fy = static_cast<float>(y - y0);
  const uint8_t* r0 = gray.ptr<uint8_t>(y0) + x0;
  const uint8_t* r1 = gray.ptr<uint8_t>(y0 + 1) + x0;
  return (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
}

bool inside(const cv::Mat& gray, const cv::Point2d& p) {
  return p.x >= 0 && p.y >= 0 && p.x < gray.cols - 1 && p.y < gray.rows - 1;
}

// Total-least-squares line n·p = c (|n| = 1) through the points.
cv::Vec3d fit_line(const std::vector<cv::Point2d>& points) {
  cv::Point2d mean(0, 0);
  for (const cv::Point2d& p : points) mean += p;
  mean *= 1.0 / static_cast<double>(points.size());
  double sxx = 0, sxy = 0, syy = 0;
  for (const cv::Point2d& p : points) {
    const cv::Point2d q = p - mean;
    sxx += q.x * q.x;
    sxy += q.x * q.y;
    syy += q.y * q.y;
  }
  const double angle = 0.5 * std::atan2(2 * sxy, sxx - syy);  // direction of most spread
  const double nx = -std::sin(angle), ny = std::cos(angle);
  return {nx, ny, nx * mean.x + ny * mean.y};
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

double MarkerTracker::reprojection_rms(const Eigen::Matrix4d& T_cam_case, std::size_t first,
                                       std::size_t last) const {
  double sum_sq = 0.0;
  for (std::size_t m = first; m < last; ++m) {
    const Seen& seen = seen_[m];
    for (std::size_t i = 0; i < 4; ++i) {
      const cv::Point3d& p = case_corners_[seen.layout_index][i];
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

MarkerTracker::MarkerTracker(const config::TrackingConfig& tracking,
                             const model::Intrinsics& intrinsics,
                             const model::Distortion& distortion, const TrackerOptions& options,
                             const std::vector<config::LayoutMarker>& layout)
    : config_(tracking),
      options_(options),
      dictionary_(dictionary_by_name(tracking.dictionary)),
      parameters_(cv::aruco::DetectorParameters::create()),
      intrinsics_(intrinsics),
      distortion_model_(distortion),
      distortion_(distortion.k1, distortion.k2, distortion.p1, distortion.p2, distortion.k3),
      layout_(layout),
      rigid_(!layout.empty()),
      marker_cells_(dictionary_->markerSize + 2) {
  // Without sub-pixel corners the pose inherits whole-pixel corner error, which at
  // 400 mm is about 0.8 mm per pixel; see TrackerOptions for the methods.
  parameters_->cornerRefinementMethod = opencv_method(options_.refinement);
  parameters_->cornerRefinementWinSize = std::max(1, options_.subpix_window_px);
  parameters_->cornerRefinementMaxIterations = options_.subpix_max_iterations;
  parameters_->cornerRefinementMinAccuracy = options_.subpix_min_accuracy_px;
  if (!(options_.detect_scale > 0.0 && options_.detect_scale <= 1.0)) {
    throw Error("tracking: detect_scale " + std::to_string(options_.detect_scale) +
                " must be greater than 0 and at most 1");
  }
  if (!rigid_) {
    for (int id : tracking.marker_ids) {
      config::LayoutMarker marker;
      marker.id = id;
      marker.size_mm = tracking.marker_size_mm;
      layout_.push_back(marker);
    }
  }
  const int dictionary_size = dictionary_->bytesList.rows;
  for (std::size_t m = 0; m < layout_.size(); ++m) {
    const config::LayoutMarker& marker = layout_[m];
    const std::string name =
        "marker " + std::to_string(marker.id) + " (layout entry " + std::to_string(m + 1) + ")";
    if (marker.id < 0 || marker.id >= dictionary_size) {
      throw Error("tracking: " + name + " is not in " + tracking.dictionary + " (ids 0.." +
                  std::to_string(dictionary_size - 1) + ")");
    }
    if (!(marker.size_mm > 0)) throw Error("tracking: " + name + " needs a positive size_mm");
    Eigen::Matrix4d T_case_marker;
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) T_case_marker(r, c) = marker.T_case_marker[r * 4 + c];
    }
    square_corners_.push_back(square_corners(marker.size_mm));
    std::array<cv::Point3d, 4> in_case;
    for (std::size_t i = 0; i < 4; ++i) {
      const cv::Point3d& p = square_corners_.back()[i];
      const Eigen::Vector4d q = T_case_marker * Eigen::Vector4d(p.x, p.y, p.z, 1.0);
      in_case[i] = cv::Point3d(q.x(), q.y(), q.z());
    }
    case_corners_.push_back(in_case);
    T_marker_case_.push_back(T_case_marker.inverse());
  }
  if (layout_.empty()) throw Error("tracking: no marker ids");
  // Sized once for the whole layout, so that the steady state does not allocate.
  seen_.reserve(layout_.size());
  distorted_.reserve(4 * layout_.size());
  normalized_.reserve(4 * layout_.size());
  joint_object_.reserve(4 * layout_.size());
  last_corners_.reserve(4 * layout_.size());
}

void MarkerTracker::reset() {
  branches_valid_ = false;
  last_corners_.clear();
}

void MarkerTracker::detect(const cv::Mat& gray, const cv::Rect& roi, double s) {
  const cv::Mat view = gray(roi);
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

bool MarkerTracker::find_case_markers() {
  seen_.clear();
  for (std::size_t m = 0; m < layout_.size(); ++m) {
    const auto it = std::find(ids_.begin(), ids_.end(), layout_[m].id);
    if (it == ids_.end()) continue;
    Seen seen;
    seen.layout_index = m;
    seen.detection = static_cast<std::size_t>(it - ids_.begin());
    seen_.push_back(seen);
    // Alternatives: the first of the list in view carries the pose.
    if (!rigid_) break;
  }
  return !seen_.empty();
}

cv::Point2d MarkerTracker::undistort_pixel(const cv::Point2d& p) const {
  const double yd = (p.y - intrinsics_.cy) / intrinsics_.fy;
  const double xd = (p.x - intrinsics_.cx - intrinsics_.skew * yd) / intrinsics_.fx;
  // Fixed-point inversion of the distortion (as cv::undistortPoints does): converges in
  // a few steps for the mild lenses of webcams, without allocating per point.
  Eigen::Vector2d x(xd, yd);
  for (int i = 0; i < 10; ++i) x -= distortion_model_.distort(x) - Eigen::Vector2d(xd, yd);
  return {intrinsics_.fx * x.x() + intrinsics_.skew * x.y() + intrinsics_.cx,
          intrinsics_.fy * x.y() + intrinsics_.cy};
}

cv::Point2d MarkerTracker::distort_pixel(const cv::Point2d& p) const {
  const double y = (p.y - intrinsics_.cy) / intrinsics_.fy;
  const double x = (p.x - intrinsics_.cx - intrinsics_.skew * y) / intrinsics_.fx;
  const Eigen::Vector2d d = distortion_model_.distort(Eigen::Vector2d(x, y));
  return {intrinsics_.fx * d.x() + intrinsics_.skew * d.y() + intrinsics_.cx,
          intrinsics_.fy * d.y() + intrinsics_.cy};
}

// The marker's outline is four straight black-to-white steps (black border inside, the
// white quiet zone outside), each tens of pixels long: a far better-posed measurement
// than the grey-level saddle cv::cornerSubPix looks for at a corner, which on an
// L-shaped corner of a blurred square is pulled inwards. Each edge is sampled by
// profiles across it; the edge's position on a profile is found from the area under the
// profile's normalised light fraction, which a blur of any shape preserves, so it is
// unbiased for a symmetric or asymmetric point spread. A line is fitted to those
// positions and adjacent lines are intersected. Profiles stay a cell away from the
// corners (where the neighbouring edge bleeds in) and within 0.6 cell of the edge (so
// they do not reach the marker's inner bits). With a distorting lens the points are
// moved to ideal pixels first, where the edges are straight.
bool MarkerTracker::refine_edge_lines(const cv::Mat& gray, std::vector<cv::Point2f>& corners) {
  std::array<cv::Point2d, 4> c;
  for (std::size_t i = 0; i < 4; ++i) c[i] = corners[i];
  const std::array<cv::Point2d, 4> start = c;
  const bool distorted = !distortion_model_.is_zero();
  double cell = 0;
  for (int pass = 0; pass < kEdgePasses; ++pass) {
    std::array<cv::Vec3d, 4> lines;
    for (std::size_t e = 0; e < 4; ++e) {
      const cv::Point2d a = c[e];
      const cv::Point2d ab = c[(e + 1) % 4] - a;
      const double length = std::hypot(ab.x, ab.y);
      if (!(length > 8.0)) return false;
      const cv::Point2d d = ab * (1.0 / length);
      // ArUco's corners run clockwise in the image (y down), so this normal points out.
      const cv::Point2d n(d.y, -d.x);
      // A slanted marker's cells are narrower across this edge than along it: the profile
      // must stay within the border cell and the quiet zone as measured across, i.e. by
      // the distance of the opposite corners from this edge's line.
      cell = length / marker_cells_;
      const double across =
          std::min(std::abs((c[(e + 2) % 4] - a).dot(n)), std::abs((c[(e + 3) % 4] - a).dot(n))) /
          marker_cells_;
      const double h = std::max(2.0, 0.6 * across);
      const double margin = std::max(cell, h);
      const double usable = length - 2 * margin;
      if (!(usable > 0)) return false;
      const int profiles = std::clamp(static_cast<int>(usable), 4, kMaxProfiles);
      const int samples = 2 * static_cast<int>(std::ceil(h / kProfileStepPx)) + 1;
      const double ds = 2 * h / (samples - 1);
      const int quarter = std::max(2, samples / 4);
      profile_.resize(static_cast<std::size_t>(samples));
      edge_points_.clear();
      for (int k = 0; k < profiles; ++k) {
        const cv::Point2d p = a + d * (margin + usable * (k + 0.5) / profiles);
        if (!inside(gray, p - n * h) || !inside(gray, p + n * h)) continue;
        for (int j = 0; j < samples; ++j) {
          const double s = -h + j * ds;
          profile_[static_cast<std::size_t>(j)] = bilinear(gray, p.x + n.x * s, p.y + n.y * s);
        }
        double dark = 0, light = 0;
        for (int j = 0; j < quarter; ++j) {
          dark += profile_[static_cast<std::size_t>(j)];
          light += profile_[static_cast<std::size_t>(samples - 1 - j)];
        }
        dark /= quarter;
        light /= quarter;
        if (light - dark < kMinContrast) continue;
        // Trapezoid rule: ∫ light fraction over [−h, h] = h − (edge position).
        double area = 0;
        for (int j = 0; j < samples; ++j) {
          const double w = (j == 0 || j == samples - 1) ? 0.5 : 1.0;
          area += w * (profile_[static_cast<std::size_t>(j)] - dark);
        }
        const double s_edge = h - area * ds / (light - dark);
        if (std::abs(s_edge) > 0.75 * h) continue;  // not this edge: a blob or a gap
        const cv::Point2d q = p + n * s_edge;
        edge_points_.push_back(distorted ? undistort_pixel(q) : q);
      }
      if (edge_points_.size() < 4) return false;
      lines[e] = fit_line(edge_points_);
    }
    // Corner i starts edge i and ends edge i − 1.
    for (std::size_t i = 0; i < 4; ++i) {
      const cv::Vec3d& l1 = lines[(i + 3) % 4];
      const cv::Vec3d& l2 = lines[i];
      const double det = l1[0] * l2[1] - l2[0] * l1[1];
      if (!(std::abs(det) > 1e-6)) return false;
      const cv::Point2d x((l1[2] * l2[1] - l2[2] * l1[1]) / det,
                          (l1[0] * l2[2] - l2[0] * l1[2]) / det);
      c[i] = distorted ? distort_pixel(x) : x;
    }
  }
  // A corner that moved by more than half a cell was not this marker's corner.
  for (std::size_t i = 0; i < 4; ++i) {
    const cv::Point2d m = c[i] - start[i];
    if (!(std::hypot(m.x, m.y) <= std::max(2.0, 0.5 * cell))) return false;
  }
  for (std::size_t i = 0; i < 4; ++i) corners[i] = cv::Point2f(c[i]);
  return true;
}

void MarkerTracker::refine(const cv::Mat& gray, std::array<cv::Point2f, 4>& corners) {
  std::copy(corners.begin(), corners.end(), refined_.begin());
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
    if (!refine_edge_lines(gray, refined_)) subpix(0);
  }
  std::copy(refined_.begin(), refined_.end(), corners.begin());
}

void MarkerTracker::normalize_seen() {
  // OpenCV's undistortion and PnP read fx, fy, cx and cy only, but the paper's K has a
  // skew γ. So the corners are taken to normalised coordinates here, skew included, then
  // undistorted, and the pose is solved for an ideal camera (K = I, no distortion).
  distorted_.clear();
  for (const Seen& seen : seen_) {
    for (const cv::Point2f& p : seen.corners) {
      const double y = (p.y - intrinsics_.cy) / intrinsics_.fy;
      const double x = (p.x - intrinsics_.cx - intrinsics_.skew * y) / intrinsics_.fx;
      distorted_.emplace_back(x, y);
    }
  }
  cv::undistortPoints(distorted_, normalized_, cv::Matx33d::eye(), distortion_);
}

bool MarkerTracker::solve(TrackResult& result) {
  // The largest marker in view has the best-measured corners; its two IPPE poses seed
  // the solution.
  std::size_t primary = 0;
  for (std::size_t m = 1; m < seen_.size(); ++m) {
    if (seen_[m].perimeter_px > seen_[primary].perimeter_px) primary = m;
  }
  std::swap(seen_[0], seen_[primary]);
  normalize_seen();
  const Seen& first = seen_[0];
  const Eigen::Matrix4d& T_marker_case = T_marker_case_[first.layout_index];
  std::copy(normalized_.begin(), normalized_.begin() + 4, marker_normalized_.begin());

  // Up to two candidate poses of the case, each with its RMS over the corners it fits.
  std::array<Eigen::Matrix4d, 2> candidates;
  std::array<double, 2> errors{};
  std::size_t count = 0;
  cv::solvePnPGeneric(square_corners_[first.layout_index], marker_normalized_, cv::Matx33d::eye(),
                      cv::noArray(), rvecs_, tvecs_, false, cv::SOLVEPNP_IPPE_SQUARE);
  for (std::size_t i = 0; i < rvecs_.size() && count < 2; ++i) {
    candidates[count] = to_transform(rvecs_[i], tvecs_[i]) * T_marker_case;
    errors[count] = reprojection_rms(candidates[count], 0, 1);
    if (errors[count] <= kMaxReprojectionPx) ++count;
  }
  if (count == 0) {
    // OpenCV 4.6's IPPE degenerates on an exactly fronto-parallel square (it returns a
    // rotation tens of degrees off with an error of pixels), which a synthetic frame can
    // produce; a residual no sub-pixel corner set can have hands the problem to SQPNP, a
    // globally optimal solver that has no such case.
    cv::Vec3d rvec;
    cv::Vec3d tvec;
    if (cv::solvePnP(square_corners_[first.layout_index], marker_normalized_, cv::Matx33d::eye(),
                     cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_SQPNP)) {
      candidates[0] = to_transform(cv::Mat(rvec), cv::Mat(tvec)) * T_marker_case;
      errors[0] = reprojection_rms(candidates[0], 0, 1);
      if (errors[0] <= kMaxReprojectionPx) count = 1;
    }
  }
  if (count == 0) return false;

  // With more markers in view, each candidate is refined over all their corners; a
  // marker that does not fit (misdetected, or knocked off the model) leaves the solution
  // to the primary marker alone.
  std::size_t used = 1;
  if (seen_.size() > 1) {
    joint_object_.clear();
    for (const Seen& seen : seen_) {
      const std::array<cv::Point3d, 4>& c = case_corners_[seen.layout_index];
      joint_object_.insert(joint_object_.end(), c.begin(), c.end());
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
      cv::solvePnPRefineLM(joint_object_, normalized_, cv::Matx33d::eye(), cv::noArray(), rvec,
                           tvec);
      joint[k] = to_transform(cv::Mat(rvec), cv::Mat(tvec));
      joint_errors[k] = reprojection_rms(joint[k], 0, seen_.size());
      all_fit = all_fit && joint_errors[k] <= kMaxReprojectionPx;
    }
    if (all_fit || joint_errors[0] <= kMaxReprojectionPx) {
      if (!all_fit) count = 1;
      candidates = joint;
      errors = joint_errors;
      used = seen_.size();
    }
  }
  if (count == 2 && errors[1] < errors[0]) {
    std::swap(candidates[0], candidates[1]);
    std::swap(errors[0], errors[1]);
  }

  // The planar ambiguity: two poses, mirror images about the line of sight, that
  // reproject alike when the markers are small or seen square-on. One frame's residuals
  // then say little (corner noise decides which fits better), but the evidence adds up:
  // the two branches are followed from frame to frame, each frame's poses matched to
  // them by rotation, and each branch sums its poses' squared residuals with forgetting.
  // The branch drawn changes only when the other's sum is kSwitchRatio times smaller, so
  // the pose neither flips with the noise of one frame nor stays on a wrong branch once
  // the frames say otherwise.
  std::size_t chosen = 0;
  const bool two_branches =
      count == 2 && rotation_angle_deg(candidates[0], candidates[1]) > kAmbiguityAngleDeg;
  if (!two_branches) {
    // Poses that nearly coincide leave the branches as they were; one clear pose ends
    // the ambiguity.
    if (count < 2) branches_valid_ = false;
  } else if (!options_.temporal_disambiguation) {
    result.ambiguous = errors[1] < std::max(kAmbiguityRatio * errors[0], kAlikePx);
  } else {
    std::array<std::size_t, 2> branch_of = {0, 1};  // candidate k follows branch_of[k]
    if (branches_valid_) {
      const auto angle = [&](std::size_t k, std::size_t b) {
        const Eigen::Quaterniond q(candidates[k].topLeftCorner<3, 3>());
        return branches_[b].rotation.angularDistance(q);
      };
      if (angle(0, 1) + angle(1, 0) < angle(0, 0) + angle(1, 1)) branch_of = {1, 0};
    }
    for (std::size_t k = 0; k < 2; ++k) {
      Branch& b = branches_[branch_of[k]];
      const double evidence = errors[k] * errors[k];
      b.score = branches_valid_ ? kBranchMemory * b.score + evidence : evidence;
      // The branch's rotation follows its poses smoothed, so that matching the next
      // frame's poses to the branches is not thrown by one frame's noise.
      const Eigen::Quaterniond q(candidates[k].topLeftCorner<3, 3>());
      b.rotation = branches_valid_ ? b.rotation.slerp(kBranchFollow, q) : q;
    }
    // Residuals of single frames decide nothing near the noise level, so the branch drawn
    // last frame stays unless the other one's evidence is clearly better.
    const std::size_t winner = branches_[0].score <= branches_[1].score ? 0 : 1;
    if (!branches_valid_) {
      current_branch_ = winner;
    } else if (kSwitchRatio * branches_[1 - current_branch_].score <
               branches_[current_branch_].score) {
      current_branch_ = 1 - current_branch_;
    }
    branches_valid_ = true;
    chosen = branch_of[0] == current_branch_ ? 0 : 1;
    const double loser_score = branches_[1 - winner].score;
    result.ambiguous = loser_score < kAmbiguityRatio * branches_[winner].score + kAlikeScore;
  }
  result.T_cam_marker = candidates[chosen];
  result.reprojection_error_px = errors[chosen];
  result.markers_used = static_cast<int>(used);
  if (used < seen_.size()) seen_.resize(used);
  return true;
}

TrackResult MarkerTracker::track(const cv::Mat& gray) {
  TrackResult result;
  const int64_t t0 = monotonic_us();
  const cv::Rect full(0, 0, gray.cols, gray.rows);
  bool searched_window = false;
  // A rigid layout with markers out of sight searches the whole frame now and then, so
  // that a marker coming back into view joins the solution.
  const bool due_full_search = rigid_ && last_corners_.size() < 4 * layout_.size() &&
                               ++frames_since_full_search_ >= kFullSearchEvery;
  if (options_.roi_search && !last_corners_.empty() && !due_full_search) {
    // The markers move a few pixels between frames at the head's speeds; half a side
    // of margin also keeps the white quiet zone, which ArUco needs, in the window.
    cv::Point2f lo = last_corners_.front(), hi = lo;
    for (const cv::Point2f& p : last_corners_) {
      lo = cv::Point2f(std::min(lo.x, p.x), std::min(lo.y, p.y));
      hi = cv::Point2f(std::max(hi.x, p.x), std::max(hi.y, p.y));
    }
    const cv::Rect2f box(lo, hi);
    double largest_side = 0;
    for (std::size_t i = 0; i + 3 < last_corners_.size(); i += 4) {
      largest_side =
          std::max<double>(largest_side, std::hypot(last_corners_[i + 1].x - last_corners_[i].x,
                                                    last_corners_[i + 1].y - last_corners_[i].y));
    }
    const auto margin = static_cast<float>(std::max(16.0, 0.5 * largest_side));
    const cv::Rect window =
        cv::Rect(cv::Point(static_cast<int>(box.x - margin), static_cast<int>(box.y - margin)),
                 cv::Point(static_cast<int>(box.br().x + margin) + 1,
                           static_cast<int>(box.br().y + margin) + 1)) &
        full;
    if (window.width >= 32 && window.height >= 32) {
      detect(gray, window, options_.detect_scale);
      searched_window = true;
    }
  }
  bool found = searched_window && find_case_markers();
  if (!found) {
    detect(gray, full, options_.detect_scale);
    found = find_case_markers();
  }
  // A marker far away may be too small to decode in the reduced image; the whole frame at
  // full size costs more, but only while nothing is tracked.
  if (!found && options_.detect_scale < 1.0) {
    detect(gray, full, 1.0);
    found = find_case_markers();
  }
  if (!searched_window) frames_since_full_search_ = 0;
  result.marker_ids = ids_;
  if (!found) {
    reset();
    result.detect_us = monotonic_us() - t0;
    return result;
  }

  const int64_t t_refine = monotonic_us();
  for (Seen& seen : seen_) {
    const std::vector<cv::Point2f>& detected = corners_[seen.detection];
    std::copy(detected.begin(), detected.end(), seen.corners.begin());
    refine(gray, seen.corners);
    seen.perimeter_px = 0;
    for (std::size_t i = 0; i < 4; ++i) {
      const cv::Point2f d = seen.corners[(i + 1) % 4] - seen.corners[i];
      seen.perimeter_px += std::hypot(d.x, d.y);
    }
  }
  const int64_t t1 = monotonic_us();
  result.refine_us = t1 - t_refine;
  result.detect_us = t1 - t0;

  const bool solved = solve(result);
  result.pose_us = monotonic_us() - t1;
  if (!solved) {
    result.T_cam_marker = Eigen::Matrix4d::Identity();
    result.reprojection_error_px = 0;
    result.markers_used = 0;
    result.ambiguous = false;
    reset();
    return result;
  }
  std::copy(seen_[0].corners.begin(), seen_[0].corners.end(), result.corners.begin());
  result.marker_id = layout_[seen_[0].layout_index].id;
  result.detected = true;
  last_corners_.clear();
  for (const Seen& seen : seen_) {
    last_corners_.insert(last_corners_.end(), seen.corners.begin(), seen.corners.end());
  }
  return result;
}

}  // namespace ostd::tracking
