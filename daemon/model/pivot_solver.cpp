#include "daemon/model/pivot_solver.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <vector>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/QR>
#include <Eigen/SVD>

namespace ostd::model {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", v);
  return buf;
}

// The rotation nearest (in the chordal sense) to the mean of the rotation matrices.
Eigen::Matrix3d mean_rotation(std::span<const Eigen::Matrix4d> poses) {
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (const Eigen::Matrix4d& T : poses) sum += T.topLeftCorner<3, 3>();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(sum, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

// Spans of the orientations along the principal axes of their rotation vectors about the
// mean, widest first, degrees.
std::array<double, 3> rotation_spans(std::span<const Eigen::Matrix4d> poses) {
  const Eigen::Matrix3d mean = mean_rotation(poses);
  std::vector<Eigen::Vector3d> omega;
  omega.reserve(poses.size());
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const Eigen::Matrix4d& T : poses) {
    const Eigen::AngleAxisd aa(Eigen::Matrix3d(mean.transpose() * T.topLeftCorner<3, 3>()));
    omega.push_back(aa.angle() * aa.axis());
    centre += omega.back();
  }
  centre /= static_cast<double>(omega.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& w : omega) scatter += (w - centre) * (w - centre).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  std::array<double, 3> spans{};
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d axis = eig.eigenvectors().col(2 - k);  // eigenvalues ascend
    double lo = 0, hi = 0;
    for (std::size_t i = 0; i < omega.size(); ++i) {
      const double s = axis.dot(omega[i]);
      lo = i == 0 ? s : std::min(lo, s);
      hi = i == 0 ? s : std::max(hi, s);
    }
    spans[static_cast<std::size_t>(k)] = (hi - lo) * kDeg;
  }
  std::sort(spans.begin(), spans.end(), std::greater<>());
  return spans;
}

}  // namespace

PivotResult solve_pivot(std::span<const Eigen::Matrix4d> T_ref_tool, const PivotOptions& options) {
  PivotResult r;
  r.frames = static_cast<int>(T_ref_tool.size());
  if (r.frames < std::max(options.min_frames, 3)) {
    r.problem = std::to_string(r.frames) + " frames with the tool tracked; a pivot calibration " +
                "needs at least " + std::to_string(std::max(options.min_frames, 3)) +
                " (keep the handpiece's markers in view while swinging it)";
    return r;
  }
  const std::array<double, 3> spans = rotation_spans(T_ref_tool);
  r.widest_span_deg = spans[0];
  r.rotation_span_deg = spans[1];
  r.third_span_deg = spans[2];

  const Eigen::Index n = T_ref_tool.size();
  Eigen::MatrixXd A(3 * n, 6);
  Eigen::VectorXd b(3 * n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Matrix4d& T = T_ref_tool[static_cast<std::size_t>(i)];
    A.block<3, 3>(3 * i, 0) = T.topLeftCorner<3, 3>();
    A.block<3, 3>(3 * i, 3) = -Eigen::Matrix3d::Identity();
    b.segment<3>(3 * i) = -T.topRightCorner<3, 1>();
  }
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(A);
  const Eigen::VectorXd x = qr.solve(b);
  r.tip_tool = x.head<3>();
  r.pivot_ref = x.tail<3>();
  double sum_sq = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Matrix4d& T = T_ref_tool[static_cast<std::size_t>(i)];
    const double d =
        (T.topLeftCorner<3, 3>() * r.tip_tool + T.topRightCorner<3, 1>() - r.pivot_ref).norm();
    sum_sq += d * d;
    r.max_residual_mm = std::max(r.max_residual_mm, d);
  }
  r.rms_mm = std::sqrt(sum_sq / static_cast<double>(n));

  if (r.rotation_span_deg < options.min_rotation_deg || qr.rank() < 6) {
    r.problem = "the handpiece was swung " + fmt(r.widest_span_deg) +
                "° about the axis it turned most, but only " + fmt(r.rotation_span_deg) +
                "° about any axis across it (at least " + fmt(options.min_rotation_deg) +
                "° needed): the tip is not determined along the axis it was hardly turned "
                "about; swing it in two directions, e.g. round a cone, keeping the tip in the "
                "divot";
  } else if (r.rms_mm > options.max_rms_mm) {
    r.problem = "the tips of the frames lie " + fmt(r.rms_mm) + " mm RMS (at most " +
                fmt(r.max_residual_mm) + " mm) from the fitted divot, above the limit of " +
                fmt(options.max_rms_mm) +
                " mm: the tip slipped in the divot, or the tool's poses are poor (markers "
                "small, blurred or at a grazing angle); calibrate again";
  }
  return r;
}

}  // namespace ostd::model
