#pragma once
// The marker's outline measured to sub-pixel accuracy: straight lines fitted to the
// sub-pixel edge of its black border, and the points those lines were fitted to. The
// lines give the refined corners (their intersections); the points, with their scatter
// about the lines, are the evidence a pose is tested against (pose_check.hpp).
#include <array>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "daemon/model/camera.hpp"

namespace ostd::tracking {

// One edge of the outline: the line fitted to its sub-pixel points, in ideal pixels (the
// pixels of the same camera without its lens distortion, where the edges are straight).
struct EdgeLine {
  cv::Vec3d line;        // n·p = c with |n| = 1: (nx, ny, c)
  cv::Point2d centroid;  // of the points
  double spread = 0;     // Σ s² of the points' positions s along the line from the centroid
  int points = 0;
};

// The four edges of one marker (edge e runs from corner e to corner e + 1, ArUco's order).
struct EdgeMeasurement {
  std::array<EdgeLine, 4> edges;
  // The points' squared distances from their own edge's line, summed over the four
  // edges, and its degrees of freedom (points − 2 per edge): the frame's edge noise. And
  // the sum of the products of neighbouring points' distances: blur and interpolation
  // make neighbouring profiles see the same noise, so the points are fewer independent
  // measurements than their number.
  double residual_sq = 0;
  double residual_lag1 = 0;
  int residual_dof = 0;
  bool valid = false;  // every edge has enough points

  void clear();
  // The corners where adjacent lines meet, ideal pixels; false when two are parallel.
  bool corners(std::array<cv::Point2d, 4>& out) const;
};

// Ideal (undistorted) pixels ↔ the lens's pixels of one camera.
class PixelLens {
 public:
  PixelLens(const model::Intrinsics& intrinsics, const model::Distortion& distortion);
  bool distorted() const { return distorted_; }
  cv::Point2d undistort(const cv::Point2d& p) const;
  cv::Point2d distort(const cv::Point2d& p) const;

 private:
  model::Intrinsics intrinsics_;
  model::Distortion distortion_;
  bool distorted_ = false;
};

class EdgeRefiner {
 public:
  // `marker_cells`: cells across a marker, its black border included. `coarse_error_px`:
  // how far the corners handed in may be from the true ones (detection on a reduced image
  // places them to about a reduced pixel).
  EdgeRefiner(const PixelLens& lens, int marker_cells, double coarse_error_px);
  const PixelLens& lens() const { return lens_; }

  // Refines `corners` (pixels, ArUco's order) in place and fills `out` with the points of
  // the last pass. False, leaving `corners` as they were, when an edge has too few points
  // (the image border, a torn or covered edge) or a corner would move further than the
  // coarse corners can be wrong (the lines found are not this marker's).
  bool refine(const cv::Mat& gray, std::array<cv::Point2f, 4>& corners, EdgeMeasurement& out);
  // Measures the edge points along the quadrilateral `corners` without moving them (for
  // corners refined another way). False when an edge has too few points.
  bool measure(const cv::Mat& gray, const std::array<cv::Point2f, 4>& corners,
               EdgeMeasurement& out);

 private:
  // One pass: up to `max_profiles` profiles across each edge of the quadrilateral `c`
  // (pixels), a line fitted to each edge's points. False when an edge has too few points.
  bool measure_pass(const cv::Mat& gray, const std::array<cv::Point2d, 4>& c, int max_profiles,
                    double& cell, EdgeMeasurement& out);

  PixelLens lens_;
  int marker_cells_ = 0;
  double coarse_error_px_ = 0;
  // Reused between edges and frames, so that the steady state does not allocate.
  std::vector<float> profile_;
  std::vector<cv::Point2d> points_;
};

}  // namespace ostd::tracking
