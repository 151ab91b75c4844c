#include "daemon/volume/registration.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "daemon/common/error.hpp"

namespace ostd::volume {
namespace {

std::string mm(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f mm", v);
  return buf;
}

}  // namespace

FiducialFit fit_fiducials(const std::vector<Eigen::Vector3d>& in_patient,
                          const std::vector<Eigen::Vector3d>& in_case, double max_fre_mm) {
  const std::size_t n = in_patient.size();
  if (n != in_case.size()) {
    throw Error("fiducials: " + std::to_string(n) + " points in the scan but " +
                std::to_string(in_case.size()) + " on the model; they are pairs");
  }
  if (n < 3) {
    throw Error("fiducials: " + std::to_string(n) +
                " pairs; a rigid fit needs at least 3 (4 or "
                "more, spread around the region of interest, are better)");
  }
  Eigen::Matrix3Xd src(3, static_cast<Eigen::Index>(n)), dst(3, static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) {
    src.col(static_cast<Eigen::Index>(i)) = in_patient[i];
    dst.col(static_cast<Eigen::Index>(i)) = in_case[i];
  }
  // Collinear (or coincident) points leave a rotation about their line free.
  const Eigen::Vector3d mean = dst.rowwise().mean();
  const Eigen::Matrix3d spread = (dst.colwise() - mean) * (dst.colwise() - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(spread);
  if (eig.eigenvalues()(1) < 1e-6 * std::max(1.0, eig.eigenvalues()(2)) ||
      eig.eigenvalues()(1) < 1e-6) {
    throw Error("fiducials: the points on the model lie on one line; pick them spread out");
  }
  FiducialFit fit;
  fit.T_case_patient = Eigen::umeyama(src, dst, false);
  fit.case_points = in_case;
  double sum_sq = 0;
  std::size_t worst = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d moved = fit.T_case_patient.topLeftCorner<3, 3>() * in_patient[i] +
                                  fit.T_case_patient.topRightCorner<3, 1>();
    fit.residuals_mm.push_back((moved - in_case[i]).norm());
    sum_sq += fit.residuals_mm.back() * fit.residuals_mm.back();
    if (fit.residuals_mm[i] > fit.residuals_mm[worst]) worst = i;
  }
  fit.fre_mm = std::sqrt(sum_sq / static_cast<double>(n));
  if (!(fit.fre_mm <= max_fre_mm)) {
    throw Error("fiducials: registration error " + mm(fit.fre_mm) + " is above the " +
                mm(max_fre_mm) + " allowed; fiducial " + std::to_string(worst + 1) + " is off by " +
                mm(fit.residuals_mm[worst]) +
                " (a point picked wrongly, or the pairs out of order?)");
  }
  return fit;
}

double FiducialFit::predicted_tre_mm(const Eigen::Vector3d& target) const {
  const std::size_t n = case_points.size();
  if (n < 3) return 0;
  // FLE from FRE: <FRE²> = (1 − 2/N) FLE². Then <TRE²(r)> = FLE²/N (1 + 1/3 Σ d_k²/f_k²),
  // d_k the target's distance from principal axis k of the fiducials, f_k the RMS distance
  // of the fiducials from it.
  const double fle_sq = fre_mm * fre_mm / std::max(1e-9, 1.0 - 2.0 / static_cast<double>(n));
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : case_points) mean += p;
  mean /= static_cast<double>(n);
  Eigen::Matrix3d spread = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& p : case_points) spread += (p - mean) * (p - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(spread);
  const Eigen::Vector3d r = target - mean;
  double sum = 0;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d axis = eig.eigenvectors().col(k);
    const double d_sq = (r - r.dot(axis) * axis).squaredNorm();
    double f_sq = 0;
    for (const Eigen::Vector3d& p : case_points) {
      const Eigen::Vector3d q = p - mean;
      f_sq += (q - q.dot(axis) * axis).squaredNorm();
    }
    f_sq /= static_cast<double>(n);
    sum += d_sq / std::max(f_sq, 1e-12);
  }
  return std::sqrt(fle_sq / static_cast<double>(n) * (1.0 + sum / 3.0));
}

}  // namespace ostd::volume
