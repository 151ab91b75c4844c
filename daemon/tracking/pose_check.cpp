#include "daemon/tracking/pose_check.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "daemon/model/camera.hpp"

namespace ostd::tracking {
namespace {

// z with P(N(0, 1) > z) = tail, by bisection on erfc: a few dozen steps, once per
// threshold.
double normal_upper_quantile(double tail) {
  double lo = -10, hi = 10;
  for (int i = 0; i < 80; ++i) {
    const double mid = 0.5 * (lo + hi);
    if (0.5 * std::erfc(mid / std::sqrt(2.0)) > tail) {
      lo = mid;
    } else {
      hi = mid;
    }
  }
  return 0.5 * (lo + hi);
}

}  // namespace

double chi_square_quantile(int dof, double tail) {
  const double k = dof;
  const double z = normal_upper_quantile(tail);
  const double a = 2.0 / (9.0 * k);
  const double c = 1.0 - a + z * std::sqrt(a);
  return k * c * c * c;
}

PoseChecker::PoseChecker(const model::Intrinsics& intrinsics, const PoseCheckOptions& options,
                         std::size_t max_markers)
    : intrinsics_(intrinsics), options_(options) {
  markers_.reserve(max_markers);
  thresholds_.resize(max_markers + 1, 0.0);
  for (std::size_t m = 1; m <= max_markers; ++m) {
    thresholds_[m] = chi_square_quantile(static_cast<int>(8 * m - 6), options_.false_alarm);
  }
}

void PoseChecker::clear() {
  markers_.clear();
  residual_sq_ = 0;
  residual_lag1_ = 0;
  residual_dof_ = 0;
}

void PoseChecker::add(const EdgeMeasurement& edges,
                      const std::array<cv::Point3d, 4>& corners_case) {
  std::array<cv::Point2d, 4> corners;
  if (!edges.valid || !edges.corners(corners)) return;
  Marker m;
  m.edges = edges.edges;
  for (std::size_t i = 0; i < 4; ++i) {
    m.corners[i] = Eigen::Vector2d(corners[i].x, corners[i].y);
    m.corners_case[i] = Eigen::Vector3d(corners_case[i].x, corners_case[i].y, corners_case[i].z);
  }
  for (std::size_t i = 0; i < 4; ++i)
    m.side_px += 0.25 * (m.corners[(i + 1) % 4] - m.corners[i]).norm();
  markers_.push_back(m);
  residual_sq_ += edges.residual_sq;
  residual_lag1_ += edges.residual_lag1;
  residual_dof_ += edges.residual_dof;
}

void PoseChecker::prepare() {
  prepared_ = true;
  if (markers_.empty() || residual_dof_ <= 0) return;
  const double point_var = residual_sq_ / residual_dof_;
  edge_noise_px_ = std::sqrt(point_var);
  const double rho = std::clamp(residual_lag1_ / residual_sq_, 0.0, 0.99);
  const double var = std::min(options_.max_noise_inflation, (1 + rho) / (1 - rho)) * point_var;
  for (Marker& m : markers_) {
    // δ: each line's shift along its normal at its two corners (start, end); lines are
    // fitted independently, so their covariance is block-diagonal, one 2×2 block a line:
    // a shift of σ²/n and a turn of σ²/Σs² about the centroid.
    Eigen::Matrix<double, 8, 8> C_delta = Eigen::Matrix<double, 8, 8>::Zero();
    for (std::size_t e = 0; e < 4; ++e) {
      const EdgeLine& edge = m.edges[e];
      const Eigen::Vector2d d(-edge.line[1], edge.line[0]);  // along the line
      const Eigen::Vector2d centroid(edge.centroid.x, edge.centroid.y);
      const double s[2] = {d.dot(m.corners[e] - centroid),
                           d.dot(m.corners[(e + 1) % 4] - centroid)};
      const double n = edge.points;
      for (int a = 0; a < 2; ++a) {
        for (int b = 0; b < 2; ++b) {
          C_delta(static_cast<int>(2 * e) + a, static_cast<int>(2 * e) + b) =
              var * (1.0 / n + s[a] * s[b] / edge.spread);
        }
      }
    }
    // Corner i lies on lines i − 1 (their end) and i (their start): n_{i−1}·Δ = δ_{i−1,end},
    // n_i·Δ = δ_{i,start}.
    Eigen::Matrix<double, 8, 8> M = Eigen::Matrix<double, 8, 8>::Zero();
    for (std::size_t i = 0; i < 4; ++i) {
      const cv::Vec3d& before = m.edges[(i + 3) % 4].line;
      const cv::Vec3d& after = m.edges[i].line;
      Eigen::Matrix2d A;
      A << before[0], before[1], after[0], after[1];
      const Eigen::Matrix2d A_inv = A.inverse();
      const int row = static_cast<int>(2 * i);
      M.block<2, 1>(row, static_cast<int>(2 * ((i + 3) % 4) + 1)) = A_inv.col(0);
      M.block<2, 1>(row, static_cast<int>(2 * i)) = A_inv.col(1);
    }
    const double floor_px =
        std::max(options_.min_corner_sigma_px, options_.shape_tolerance * m.side_px);
    const Eigen::Matrix<double, 8, 8> C =
        M * C_delta * M.transpose() + floor_px * floor_px * Eigen::Matrix<double, 8, 8>::Identity();
    // C = L Lᵀ, so W = L⁻¹ whitens.
    const Eigen::LLT<Eigen::Matrix<double, 8, 8>> llt(C);
    m.whiten = llt.matrixL().solve(Eigen::Matrix<double, 8, 8>::Identity());
  }
}

Eigen::Matrix<double, 8, 1> PoseChecker::whitened_residual(const Marker& m,
                                                           const Eigen::Matrix4d& T) const {
  Eigen::Matrix<double, 8, 1> r;
  for (std::size_t i = 0; i < 4; ++i) {
    r.segment<2>(static_cast<int>(2 * i)) =
        model::project(intrinsics_, T, m.corners_case[i]) - m.corners[i];
  }
  return m.whiten * r;  // NaN for a corner behind the camera
}

double PoseChecker::chi2(const Eigen::Matrix4d& T) const {
  double sum = 0;
  for (const Marker& m : markers_) sum += whitened_residual(m, T).squaredNorm();
  return std::isfinite(sum) ? sum : std::numeric_limits<double>::infinity();
}

PoseFit PoseChecker::fit(const Eigen::Matrix4d& T_cam_case) const {
  PoseFit fit;
  if (!prepared_ || markers_.empty() || residual_dof_ <= 0) return fit;
  fit.edge_noise_px = edge_noise_px_;
  fit.chi2 = chi2(T_cam_case);
  fit.dof = static_cast<int>(8 * markers_.size()) - 6;
  fit.threshold = thresholds_[std::min(markers_.size(), thresholds_.size() - 1)];
  return fit;
}

}  // namespace ostd::tracking
