#pragma once
// Does a pose explain what the frame shows? Each marker's outline was measured as four
// lines fitted to sub-pixel edge points (edge_refinement.hpp); their scatter about the
// lines is this frame's edge noise, and from it follows how well the lines' corners are
// known: a covariance per marker. A pose projects each marker's corners; the residual of
// the measured corners against the projected ones, weighted by that covariance, is a
// chi-square variable with 8·markers − 6 degrees of freedom when the pose is right. A
// wrong pose — a corner that was not refined, a marker misdetected, the other branch of
// the planar ambiguity — gives a value far in its tail even when its RMS in pixels is
// small: four corners leave a single square only two degrees of freedom to show a
// problem in, and the solver hides most of a corner's error in the pose.
#include <array>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/types.hpp>

#include "daemon/model/camera.hpp"
#include "daemon/tracking/edge_refinement.hpp"

namespace ostd::tracking {

struct PoseFit {
  double chi2 = 0;           // the weighted corner residual
  int dof = 0;               // 8 · markers − 6
  double threshold = 0;      // chi2 above this: the pose does not explain the frame
  double edge_noise_px = 0;  // the frame's edge-point noise (σ), pixels
  bool passed() const { return dof > 0 && chi2 <= threshold; }
};

struct PoseCheckOptions {
  // The probability that a right pose fails: the false alarm rate, per frame.
  double false_alarm = 1e-4;
  // Neighbouring edge points share noise (blur, interpolation), so they are fewer
  // independent measurements than their number. The corner covariance is scaled by
  // (1 + ρ) / (1 − ρ), ρ the correlation of neighbouring points' residuals measured in
  // the frame (the variance of the mean of an AR(1) series), at most this much.
  double max_noise_inflation = 10.0;
  // What the model cannot explain even when the pose is right: a printed marker is not an
  // exact square (printers scale the two axes differently by a few tenths of a percent)
  // and the calibration is not exact. Added to each corner's standard deviation, as a
  // fraction of the marker's side in pixels.
  double shape_tolerance = 0.001;
  // The same floor in pixels, for markers so small that the fraction is below it.
  double min_corner_sigma_px = 0.05;
};

class PoseChecker {
 public:
  PoseChecker(const model::Intrinsics& intrinsics, const PoseCheckOptions& options,
              std::size_t max_markers);

  // The markers of one frame: their measured outlines and their corners in the case frame
  // (ArUco's order). A marker without a valid measurement cannot be checked and is not
  // added. The edge noise is pooled over the markers added.
  void clear();
  void add(const EdgeMeasurement& edges, const std::array<cv::Point3d, 4>& corners_case);
  // After the last add(): pools the edge noise and weighs each marker's corners by it.
  void prepare();
  std::size_t size() const { return markers_.size(); }

  // The fit of T_cam_case (mm) to the markers added; dof 0 (never passed) without any.
  PoseFit fit(const Eigen::Matrix4d& T_cam_case) const;

 private:
  struct Marker {
    std::array<EdgeLine, 4> edges;
    std::array<Eigen::Vector2d, 4> corners;  // measured: the lines' intersections, ideal px
    std::array<Eigen::Vector3d, 4> corners_case;
    double side_px = 0;
    // W with Wᵀ W = C⁻¹, C the covariance of the 8 corner coordinates: W·residual is a
    // vector of independent unit normals when the pose is right.
    Eigen::Matrix<double, 8, 8> whiten = Eigen::Matrix<double, 8, 8>::Zero();
  };
  Eigen::Matrix<double, 8, 1> whitened_residual(const Marker& m, const Eigen::Matrix4d& T) const;
  double chi2(const Eigen::Matrix4d& T) const;
  model::Intrinsics intrinsics_;
  PoseCheckOptions options_;
  std::vector<Marker> markers_;
  std::vector<double> thresholds_;  // per number of markers
  double residual_sq_ = 0;
  double residual_lag1_ = 0;
  int residual_dof_ = 0;
  double edge_noise_px_ = 0;
  bool prepared_ = false;
};

// The chi-square quantile with `dof` degrees of freedom that a chi-square variable exceeds
// with probability `tail` (Wilson–Hilferty; within a few percent of the exact value for
// the tails used here).
double chi_square_quantile(int dof, double tail);

}  // namespace ostd::tracking
