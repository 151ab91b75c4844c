#include "daemon/tracking/marker_tracker.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <utility>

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
  return cv::aruco::getPredefinedDictionary(aruco_dictionary_id(name));
}

MarkerTracker::MarkerTracker(const config::TrackingConfig& tracking,
                             const model::Intrinsics& intrinsics,
                             const model::Distortion& distortion, const TrackerOptions& options)
    : config_(tracking),
      options_(options),
      dictionary_(dictionary_by_name(tracking.dictionary)),
      parameters_(cv::aruco::DetectorParameters::create()),
      intrinsics_(intrinsics),
      distortion_model_(distortion),
      distortion_(distortion.k1, distortion.k2, distortion.p1, distortion.p2, distortion.k3),
      object_points_(square_corners(tracking.marker_size_mm)),
      marker_cells_(dictionary_->markerSize + 2) {
  // Without sub-pixel corners the pose inherits whole-pixel corner error, which at
  // 400 mm is about 0.8 mm per pixel; see TrackerOptions for the methods.
  parameters_->cornerRefinementMethod = opencv_method(options_.refinement);
  parameters_->cornerRefinementWinSize = std::max(1, options_.subpix_window_px);
  parameters_->cornerRefinementMaxIterations = options_.subpix_max_iterations;
  parameters_->cornerRefinementMinAccuracy = options_.subpix_min_accuracy_px;
  if (!(options_.detect_scale > 0.0 && options_.detect_scale <= 1.0)) {
    throw Error("tracking: detect_scale must be in (0, 1]");
  }
}

void MarkerTracker::detect(const cv::Mat& gray, const cv::Rect& roi) {
  const cv::Mat view = gray(roi);
  const double s = options_.detect_scale;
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

std::size_t MarkerTracker::find_case_marker() const {
  // The first id of the case's list that is in view carries the pose.
  for (int wanted : config_.marker_ids) {
    const auto it = std::find(ids_.begin(), ids_.end(), wanted);
    if (it != ids_.end()) return static_cast<std::size_t>(it - ids_.begin());
  }
  return ids_.size();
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
      cell = length / marker_cells_;
      const double h = std::max(2.0, 0.6 * cell);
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

TrackResult MarkerTracker::track(const cv::Mat& gray) {
  TrackResult result;
  const int64_t t0 = monotonic_us();
  const cv::Rect full(0, 0, gray.cols, gray.rows);
  bool searched_window = false;
  if (options_.roi_search && last_corners_) {
    // The marker moves a few pixels between frames at the head's speeds; half a side
    // of margin also keeps the white quiet zone, which ArUco needs, in the window.
    cv::Point2f lo = last_corners_->front(), hi = lo;
    for (const cv::Point2f& p : *last_corners_) {
      lo = cv::Point2f(std::min(lo.x, p.x), std::min(lo.y, p.y));
      hi = cv::Point2f(std::max(hi.x, p.x), std::max(hi.y, p.y));
    }
    const cv::Rect2f box(lo, hi);
    const float margin = std::max(16.0f, 0.5f * std::max(box.width, box.height));
    const cv::Rect window =
        cv::Rect(cv::Point(static_cast<int>(box.x - margin), static_cast<int>(box.y - margin)),
                 cv::Point(static_cast<int>(box.br().x + margin) + 1,
                           static_cast<int>(box.br().y + margin) + 1)) &
        full;
    if (window.width >= 32 && window.height >= 32) {
      detect(gray, window);
      searched_window = true;
    }
  }
  std::size_t found = ids_.size();
  if (searched_window) found = find_case_marker();
  if (!searched_window || found == ids_.size()) {
    detect(gray, full);
    found = find_case_marker();
  }
  result.marker_ids = ids_;
  if (found == ids_.size()) {
    last_corners_.reset();
    result.detect_us = monotonic_us() - t0;
    return result;
  }

  const int64_t t_refine = monotonic_us();
  for (std::size_t i = 0; i < 4; ++i) refined_[i] = corners_[found][i];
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
  const int64_t t1 = monotonic_us();
  result.refine_us = t1 - t_refine;
  result.detect_us = t1 - t0;

  // OpenCV's undistortion and PnP read fx, fy, cx and cy only, but the paper's K has a
  // skew γ. So the corners are taken to normalised coordinates here, skew included, then
  // undistorted, and the pose is solved for an ideal camera (K = I, no distortion).
  const std::vector<cv::Point2f>& image_points = refined_;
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
    last_corners_.reset();
    return result;
  }
  result.reprojection_error_px = best_error;
  std::copy(refined_.begin(), refined_.end(), result.corners.begin());
  last_corners_ = result.corners;
  result.marker_id = ids_[found];
  result.detected = true;
  return result;
}

}  // namespace ostd::tracking
