#include "daemon/model/eye_camera_solver.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "daemon/common/error.hpp"
#include "daemon/model/eye_calibration.hpp"
#include "daemon/model/median.hpp"
#include "daemon/model/transform.hpp"

namespace ostd::model {
namespace {

// 1.4826 × MAD estimates the standard deviation of Gaussian samples.
constexpr double kMadToSigma = 1.4826;

// Deviations above max(median + outlier_sigmas·σ, floor) are outliers, where σ is the
// robust scale of the deviations. Deviations are magnitudes (≥ 0), so only the upper side
// is tested.
double outlier_threshold(const std::vector<double>& deviations, double outlier_sigmas,
                         double floor) {
  const double med = median(deviations);
  std::vector<double> absolute(deviations.size());
  std::transform(deviations.begin(), deviations.end(), absolute.begin(),
                 [med](double d) { return std::abs(d - med); });
  const double sigma = kMadToSigma * median(absolute);
  return std::max(med + outlier_sigmas * sigma, floor);
}

double rms(const std::vector<double>& values, const std::vector<bool>& rejected) {
  double sum = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (rejected[i]) continue;
    sum += values[i] * values[i];
    ++n;
  }
  return n == 0 ? 0.0 : std::sqrt(sum / static_cast<double>(n));
}

}  // namespace

Eigen::Matrix3d average_rotations(std::span<const Eigen::Matrix3d> rotations,
                                  std::span<const double> weights) {
  if (rotations.empty()) throw Error("average_rotations: no rotations to average");
  if (!weights.empty() && weights.size() != rotations.size()) {
    throw Error("average_rotations: " + std::to_string(weights.size()) + " weights for " +
                std::to_string(rotations.size()) + " rotations");
  }
  Eigen::Matrix4d accumulator = Eigen::Matrix4d::Zero();
  double total_weight = 0.0;
  for (std::size_t i = 0; i < rotations.size(); ++i) {
    if (!is_rigid(make_rigid(rotations[i], Eigen::Vector3d::Zero()))) {
      throw Error("average_rotations: input " + std::to_string(i) + " is not a rotation");
    }
    const double w = weights.empty() ? 1.0 : weights[i];
    if (!(std::isfinite(w) && w >= 0.0)) {
      throw Error("average_rotations: weight " + std::to_string(i) + " is not finite and ≥ 0");
    }
    const Eigen::Vector4d q = Eigen::Quaterniond(rotations[i]).coeffs();
    accumulator += w * q * q.transpose();
    total_weight += w;
  }
  if (!(total_weight > 0.0)) throw Error("average_rotations: all weights are 0");
  // Symmetric, so the self-adjoint solver applies; its eigenvalues come in increasing
  // order, the last one is the largest.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> solver(accumulator);
  const Eigen::Vector4d best = solver.eigenvectors().col(3);
  Eigen::Quaterniond q;
  q.coeffs() = best;
  return q.normalized().toRotationMatrix();
}

Eigen::Vector3d geometric_median(std::span<const Eigen::Vector3d> points) {
  if (points.empty()) throw Error("geometric_median: no points");
  Eigen::Vector3d estimate = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : points) estimate += p;
  estimate /= static_cast<double>(points.size());
  // Weiszfeld converges linearly; 1e-9 mm is far below any length this code measures,
  // and 200 iterations reach it for every configuration but pathological ones.
  for (int iteration = 0; iteration < 200; ++iteration) {
    Eigen::Vector3d numerator = Eigen::Vector3d::Zero();
    double denominator = 0.0;
    for (const Eigen::Vector3d& p : points) {
      const double d = (p - estimate).norm();
      // A sample under the estimate would get an infinite weight; leaving it out of one
      // step keeps the iteration defined, and the next step sees it again.
      if (d < 1e-12) continue;
      numerator += p / d;
      denominator += 1.0 / d;
    }
    if (denominator == 0.0) break;  // every point coincides with the estimate
    const Eigen::Vector3d next = numerator / denominator;
    const double step = (next - estimate).norm();
    estimate = next;
    if (step < 1e-9) break;
  }
  return estimate;
}

EyeCameraEstimate solve_eye_camera(std::span<const EyeCameraPair> pairs,
                                   const EyeCameraSolverOptions& options) {
  if (pairs.empty()) throw Error("solve_eye_camera: no view pairs");
  const std::size_t n = pairs.size();
  std::vector<Eigen::Matrix3d> rotations(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (!is_rigid(pairs[i].T_eye_marker) || !is_rigid(pairs[i].T_cam_marker)) {
      throw Error("solve_eye_camera: pair " + std::to_string(i) + " has a non-rigid pose");
    }
    rotations[i] = compute_T_eye_cam(pairs[i].T_eye_marker, pairs[i].T_cam_marker)
                       .topLeftCorner<3, 3>();  // Eq. 6–7
  }

  EyeCameraEstimate result;
  result.rejected.assign(n, false);
  result.rotation_deviation_deg.assign(n, 0.0);
  result.translation_deviation_mm.assign(n, 0.0);
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  // Each round either keeps the same set (done) or removes at least one pair and may
  // restore others, so n + 1 rounds always suffice; a handful do in practice.
  for (std::size_t round = 0; round <= n; ++round) {
    std::vector<Eigen::Matrix3d> kept_rotations;
    for (std::size_t i = 0; i < n; ++i) {
      if (!result.rejected[i]) kept_rotations.push_back(rotations[i]);
    }
    R = average_rotations(kept_rotations);
    std::vector<Eigen::Vector3d> translations(n), kept_translations;
    for (std::size_t i = 0; i < n; ++i) {
      translations[i] = pairs[i].T_eye_marker.topRightCorner<3, 1>() -
                        R * pairs[i].T_cam_marker.topRightCorner<3, 1>();
      if (!result.rejected[i]) kept_translations.push_back(translations[i]);
    }
    t = geometric_median(kept_translations);
    for (std::size_t i = 0; i < n; ++i) {
      result.rotation_deviation_deg[i] = rotation_angle_deg(rotations[i], R);
      result.translation_deviation_mm[i] = (translations[i] - t).norm();
    }
    if (n < 3) break;

    // The thresholds come from the kept pairs only, so that the outliers already found
    // do not widen them; every pair, kept or not, is then judged against them, which lets
    // a pair rejected under a poor first estimate come back.
    std::vector<double> kept_rotation_dev, kept_translation_dev;
    for (std::size_t i = 0; i < n; ++i) {
      if (result.rejected[i]) continue;
      kept_rotation_dev.push_back(result.rotation_deviation_deg[i]);
      kept_translation_dev.push_back(result.translation_deviation_mm[i]);
    }
    const double rotation_limit = outlier_threshold(kept_rotation_dev, options.outlier_sigmas,
                                                    options.min_outlier_rotation_deg);
    const double translation_limit = outlier_threshold(kept_translation_dev, options.outlier_sigmas,
                                                       options.min_outlier_translation_mm);
    std::vector<bool> rejected(n);
    std::size_t kept = 0;
    for (std::size_t i = 0; i < n; ++i) {
      rejected[i] = result.rotation_deviation_deg[i] > rotation_limit ||
                    result.translation_deviation_mm[i] > translation_limit;
      if (!rejected[i]) ++kept;
    }
    // A combination needs a majority to stand on; when most pairs disagree with the
    // estimate, the estimate (not the pairs) is in doubt, so the set is left as it is.
    if (2 * kept <= n || rejected == result.rejected) break;
    result.rejected = rejected;
  }

  result.T_eye_cam = make_rigid(R, t);
  for (std::size_t i = 0; i < n; ++i) {
    if (result.rejected[i]) {
      result.rejected_pairs.push_back(i);
    } else {
      ++result.inliers;
    }
  }
  result.rotation_rms_deg = rms(result.rotation_deviation_deg, result.rejected);
  result.translation_rms_mm = rms(result.translation_deviation_mm, result.rejected);
  return result;
}

RobustMean robust_mean(std::span<const double> samples, double outlier_sigmas, double min_outlier) {
  if (samples.empty()) throw Error("robust_mean: no samples");
  std::vector<double> values(samples.begin(), samples.end());
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i])) {
      throw Error("robust_mean: sample " + std::to_string(i) + " is not finite");
    }
  }
  const double med = median(values);
  std::vector<double> absolute(values.size());
  std::transform(values.begin(), values.end(), absolute.begin(),
                 [med](double v) { return std::abs(v - med); });
  const double limit = std::max(outlier_sigmas * kMadToSigma * median(absolute), min_outlier);
  RobustMean result;
  result.rejected.assign(values.size(), false);
  double sum = 0.0;
  for (std::size_t i = 0; i < values.size(); ++i) {
    result.rejected[i] = absolute[i] > limit;
    if (result.rejected[i]) continue;
    sum += values[i];
    ++result.inliers;
  }
  // The median itself is always within the limit, so at least one sample is kept.
  result.value = sum / static_cast<double>(result.inliers);
  double squares = 0.0;
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!result.rejected[i]) squares += (values[i] - result.value) * (values[i] - result.value);
  }
  result.spread =
      result.inliers > 1 ? std::sqrt(squares / static_cast<double>(result.inliers - 1)) : 0.0;
  return result;
}

ScaleEstimate estimate_scale_factor(std::span<const double> w_eu_px,
                                    std::span<const double> w_ou_px) {
  const auto check = [](std::span<const double> widths, const char* name) {
    if (widths.empty()) {
      throw Error(std::string("scale factor (Eq. 8): no ") + name + " measurements");
    }
    for (std::size_t i = 0; i < widths.size(); ++i) {
      if (!(std::isfinite(widths[i]) && widths[i] > 0.0)) {
        throw Error(std::string("scale factor (Eq. 8): ") + name + " " + std::to_string(i) +
                    " is " + std::to_string(widths[i]) + " px, expected a width > 0");
      }
    }
  };
  check(w_eu_px, "W_eu");
  check(w_ou_px, "W_ou");
  const auto one_percent_of_median = [](std::span<const double> widths) {
    return 0.01 * median(std::vector<double>(widths.begin(), widths.end()));
  };
  ScaleEstimate result;
  result.w_eu_px = robust_mean(w_eu_px, 3.5, one_percent_of_median(w_eu_px));
  result.w_ou_px = robust_mean(w_ou_px, 3.5, one_percent_of_median(w_ou_px));
  result.scale_factor = scale_factor(result.w_eu_px.value, result.w_ou_px.value);
  return result;
}

Calibration make_eye_calibration(const Calibration& camera, const Eigen::Matrix4d& T_eye_cam,
                                 double scale) {
  if (!is_rigid(T_eye_cam)) throw Error("make_eye_calibration: T_eye_cam is not rigid");
  if (!(std::isfinite(scale) && scale > 0.0)) {
    throw Error("make_eye_calibration: scale factor " + std::to_string(scale) +
                " is not a number > 0");
  }
  Calibration result = camera;
  result.T_eye_cam = T_eye_cam;
  result.scale_factor = scale;
  result.P_display_cam.reset();
  return result;
}

}  // namespace ostd::model
