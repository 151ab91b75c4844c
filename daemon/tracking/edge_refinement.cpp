#include "daemon/tracking/edge_refinement.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include <Eigen/Core>

namespace ostd::tracking {
namespace {

// Profiles: samples every kProfileStepPx across the edge, at most kMaxSamples of them
// (a large marker's profile is long: its samples are spaced out to that many), at most
// kMaxProfiles per edge; a profile whose two sides differ by less than kMinContrast grey
// levels is not an edge of the marker.
constexpr double kProfileStepPx = 0.5;
constexpr int kMaxSamples = 33;
constexpr int kMaxProfiles = 64;
constexpr double kMinContrast = 12.0;
constexpr std::size_t kMinPointsPerEdge = 4;
// Passes until the corners move less than kCoarseConvergedPx: the first centres the
// profiles on the coarse corners' lines (up to a few pixels off after reduced-image
// detection), the next on the refined ones. Where a profile starts and ends depends on the
// corners, so a small marker needs a pass or two more before its corners no longer depend
// on where the detector put them. These passes take kCoarseProfiles per edge; one last
// pass with all of them then measures the edges the pose is solved from and checked
// against.
constexpr int kMaxEdgePasses = 5;
constexpr int kCoarseProfiles = 16;
constexpr double kCoarseConvergedPx = 0.05;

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

// Total-least-squares line through the points, with the points' summed squared distances
// from it.
EdgeLine fit_line(const std::vector<cv::Point2d>& points, double& residual_sq,
                  double& residual_lag1) {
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
  const double dx = std::cos(angle), dy = std::sin(angle);
  const double nx = -dy, ny = dx;
  EdgeLine edge;
  edge.line = cv::Vec3d(nx, ny, nx * mean.x + ny * mean.y);
  edge.centroid = mean;
  edge.points = static_cast<int>(points.size());
  residual_sq = 0;
  residual_lag1 = 0;
  double previous = 0;
  for (std::size_t k = 0; k < points.size(); ++k) {
    const cv::Point2d q = points[k] - mean;
    const double r = nx * q.x + ny * q.y;
    const double s = dx * q.x + dy * q.y;
    residual_sq += r * r;
    if (k > 0) residual_lag1 += r * previous;
    previous = r;
    edge.spread += s * s;
  }
  return edge;
}

}  // namespace

void EdgeMeasurement::clear() {
  edges = {};
  residual_sq = 0;
  residual_lag1 = 0;
  residual_dof = 0;
  valid = false;
}

bool EdgeMeasurement::corners(std::array<cv::Point2d, 4>& out) const {
  // Corner i starts edge i and ends edge i − 1.
  for (std::size_t i = 0; i < 4; ++i) {
    const cv::Vec3d& l1 = edges[(i + 3) % 4].line;
    const cv::Vec3d& l2 = edges[i].line;
    const double det = l1[0] * l2[1] - l2[0] * l1[1];
    if (!(std::abs(det) > 1e-6)) return false;
    out[i] =
        cv::Point2d((l1[2] * l2[1] - l2[2] * l1[1]) / det, (l1[0] * l2[2] - l2[0] * l1[2]) / det);
  }
  return true;
}

PixelLens::PixelLens(const model::Intrinsics& intrinsics, const model::Distortion& distortion)
    : intrinsics_(intrinsics), distortion_(distortion), distorted_(!distortion.is_zero()) {}

cv::Point2d PixelLens::undistort(const cv::Point2d& p) const {
  const double yd = (p.y - intrinsics_.cy) / intrinsics_.fy;
  const double xd = (p.x - intrinsics_.cx - intrinsics_.skew * yd) / intrinsics_.fx;
  // Fixed-point inversion of the distortion (as cv::undistortPoints does): converges in
  // a few steps for the mild lenses of webcams, without allocating per point.
  Eigen::Vector2d x(xd, yd);
  for (int i = 0; i < 10; ++i) x -= distortion_.distort(x) - Eigen::Vector2d(xd, yd);
  return {intrinsics_.fx * x.x() + intrinsics_.skew * x.y() + intrinsics_.cx,
          intrinsics_.fy * x.y() + intrinsics_.cy};
}

cv::Point2d PixelLens::distort(const cv::Point2d& p) const {
  const double y = (p.y - intrinsics_.cy) / intrinsics_.fy;
  const double x = (p.x - intrinsics_.cx - intrinsics_.skew * y) / intrinsics_.fx;
  const Eigen::Vector2d d = distortion_.distort(Eigen::Vector2d(x, y));
  return {intrinsics_.fx * d.x() + intrinsics_.skew * d.y() + intrinsics_.cx,
          intrinsics_.fy * d.y() + intrinsics_.cy};
}

EdgeRefiner::EdgeRefiner(const PixelLens& lens, int marker_cells, double coarse_error_px)
    : lens_(lens), marker_cells_(marker_cells), coarse_error_px_(coarse_error_px) {}

// The marker's outline is four straight black-to-white steps (black border inside, the
// white quiet zone outside), each tens of pixels long: a far better-posed measurement
// than the grey-level saddle cv::cornerSubPix looks for at a corner, which on an
// L-shaped corner of a blurred square is pulled inwards. Each edge is sampled by
// profiles across it; the edge's position on a profile is found from the area under the
// profile's normalised light fraction, which a blur of any shape preserves, so it is
// unbiased for a symmetric or asymmetric point spread. Profiles stay a cell away from the
// corners (where the neighbouring edge bleeds in) and within 0.6 cell of the edge (so
// they do not reach the marker's inner bits). With a distorting lens the points are
// moved to ideal pixels, where the edges are straight.
bool EdgeRefiner::measure_pass(const cv::Mat& gray, const std::array<cv::Point2d, 4>& c,
                               int max_profiles, double& cell, EdgeMeasurement& out) {
  out.clear();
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
    const int profiles = std::clamp(static_cast<int>(usable), 4, max_profiles);
    const int samples =
        std::min(kMaxSamples, 2 * static_cast<int>(std::ceil(h / kProfileStepPx)) + 1);
    const double ds = 2 * h / (samples - 1);
    const int quarter = std::max(2, samples / 4);
    profile_.resize(static_cast<std::size_t>(samples));
    std::vector<cv::Point2d>& points = points_;
    points.clear();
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
      points.push_back(lens_.distorted() ? lens_.undistort(q) : q);
    }
    if (points.size() < kMinPointsPerEdge) return false;
    double residual_sq = 0, residual_lag1 = 0;
    out.edges[e] = fit_line(points, residual_sq, residual_lag1);
    out.residual_sq += residual_sq;
    out.residual_lag1 += residual_lag1;
    out.residual_dof += static_cast<int>(points.size()) - 2;
  }
  out.valid = true;
  return true;
}

bool EdgeRefiner::refine(const cv::Mat& gray, std::array<cv::Point2f, 4>& corners,
                         EdgeMeasurement& out) {
  std::array<cv::Point2d, 4> c;
  for (std::size_t i = 0; i < 4; ++i) c[i] = corners[i];
  const std::array<cv::Point2d, 4> start = c;
  double cell = 0;
  bool last = false;
  for (int pass = 0; pass <= kMaxEdgePasses; ++pass) {
    last = last || pass == kMaxEdgePasses;
    std::array<cv::Point2d, 4> ideal;
    if (!measure_pass(gray, c, last ? kMaxProfiles : kCoarseProfiles, cell, out) ||
        !out.corners(ideal)) {
      out.clear();
      return false;
    }
    double moved = 0;
    for (std::size_t i = 0; i < 4; ++i) {
      const cv::Point2d next = lens_.distorted() ? lens_.distort(ideal[i]) : ideal[i];
      moved = std::max(moved, std::hypot(next.x - c[i].x, next.y - c[i].y));
      c[i] = next;
    }
    if (last) break;
    last = pass > 0 && moved < kCoarseConvergedPx;
  }
  // A corner that moved by more than half a cell, beyond what the coarse corner may be
  // off by, was not this marker's corner.
  for (std::size_t i = 0; i < 4; ++i) {
    const cv::Point2d m = c[i] - start[i];
    if (!(std::hypot(m.x, m.y) <= std::max(2.0, 0.5 * cell) + coarse_error_px_)) {
      out.clear();
      return false;
    }
  }
  for (std::size_t i = 0; i < 4; ++i) corners[i] = cv::Point2f(c[i]);
  return true;
}

bool EdgeRefiner::measure(const cv::Mat& gray, const std::array<cv::Point2f, 4>& corners,
                          EdgeMeasurement& out) {
  std::array<cv::Point2d, 4> c;
  for (std::size_t i = 0; i < 4; ++i) c[i] = corners[i];
  double cell = 0;
  if (measure_pass(gray, c, kMaxProfiles, cell, out)) return true;
  out.clear();
  return false;
}

}  // namespace ostd::tracking
