#include "daemon/model/spaam_solver.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/QR>
#include <Eigen/SVD>

#include "daemon/common/error.hpp"
#include "daemon/model/median.hpp"
#include "daemon/model/transform.hpp"

namespace ostd::model {
namespace {

using Matrix34 = Eigen::Matrix<double, 3, 4>;
using Vector12 = Eigen::Matrix<double, 12, 1>;

std::string fixed(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

// Hartley's normalisation: a similarity that moves the points' centroid to the origin
// and their mean distance from it to √dim. Returned as the homogeneous (dim+1)² matrix.
template <int Dim>
Eigen::Matrix<double, Dim + 1, Dim + 1> normalising_transform(
    const std::vector<Eigen::Matrix<double, Dim, 1>>& points) {
  Eigen::Matrix<double, Dim, 1> centroid = Eigen::Matrix<double, Dim, 1>::Zero();
  for (const auto& p : points) centroid += p;
  centroid /= static_cast<double>(points.size());
  double mean_distance = 0.0;
  for (const auto& p : points) mean_distance += (p - centroid).norm();
  mean_distance /= static_cast<double>(points.size());
  const double s = std::sqrt(static_cast<double>(Dim)) / mean_distance;
  Eigen::Matrix<double, Dim + 1, Dim + 1> T = Eigen::Matrix<double, Dim + 1, Dim + 1>::Identity();
  T.template topLeftCorner<Dim, Dim>() *= s;
  T.template topRightCorner<Dim, 1>() = -s * centroid;
  return T;
}

Matrix34 to_matrix(const Vector12& p) {
  Matrix34 P;
  for (int r = 0; r < 3; ++r) P.row(r) = p.segment<4>(4 * r).transpose();
  return P;
}

// Reprojection residuals (predicted − measured) of every point and, when `J` is given,
// their Jacobian with respect to P's 12 entries (row-major order).
Eigen::VectorXd residuals(const Vector12& p, const std::vector<Eigen::Vector4d>& X,
                          const std::vector<Eigen::Vector2d>& x, Eigen::MatrixXd* J) {
  const std::size_t n = X.size();
  Eigen::VectorXd r(2 * static_cast<Eigen::Index>(n));
  if (J) J->setZero(2 * static_cast<Eigen::Index>(n), 12);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Index row = 2 * static_cast<Eigen::Index>(i);
    const double a = p.segment<4>(0).dot(X[i]);
    const double b = p.segment<4>(4).dot(X[i]);
    const double c = p.segment<4>(8).dot(X[i]);
    r(row) = a / c - x[i].x();
    r(row + 1) = b / c - x[i].y();
    if (J) {
      J->block<1, 4>(row, 0) = X[i].transpose() / c;
      J->block<1, 4>(row, 8) = -a / (c * c) * X[i].transpose();
      J->block<1, 4>(row + 1, 4) = X[i].transpose() / c;
      J->block<1, 4>(row + 1, 8) = -b / (c * c) * X[i].transpose();
    }
  }
  return r;
}

double rms_of(const Eigen::VectorXd& r) {
  return std::sqrt(r.squaredNorm() / (0.5 * static_cast<double>(r.size())));
}

void check_geometry(std::span<const SpaamCorrespondence> c, const SpaamOptions& options) {
  const std::size_t n = c.size();
  if (n < 6) {
    throw Error("SPAAM needs at least 6 alignments, got " + std::to_string(n) +
                ": confirm more crosshair alignments (10–20 from different head positions "
                "give a stable result)");
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!c[i].p_cam_mm.allFinite() || !c[i].display_px.allFinite()) {
      throw Error("SPAAM: alignment " + std::to_string(i + 1) + " has a non-finite value");
    }
    if (!(c[i].p_cam_mm.z() > 0.0)) {
      throw Error("SPAAM: alignment " + std::to_string(i + 1) +
                  " has its point at z = " + fixed(c[i].p_cam_mm.z(), 1) +
                  " mm, not in front of the tracking camera: the points must be in "
                  "tracking-camera coordinates (mm)");
    }
  }

  std::vector<double> depths(n);
  for (std::size_t i = 0; i < n; ++i) depths[i] = c[i].p_cam_mm.z();
  const auto [lo, hi] = std::minmax_element(depths.begin(), depths.end());
  const double spread = (*hi - *lo) / median(depths);
  if (spread < options.min_depth_spread) {
    throw Error("SPAAM: all " + std::to_string(n) + " points lie at nearly one depth (" +
                fixed(*lo, 1) + " to " + fixed(*hi, 1) +
                " mm from the tracking camera, a spread of " + fixed(100.0 * spread, 1) +
                " % where at least " + fixed(100.0 * options.min_depth_spread, 0) +
                " % is needed): move your head nearer to and farther from the marker "
                "between alignments");
  }

  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& k : c) centroid += k.p_cam_mm;
  centroid /= static_cast<double>(n);
  Eigen::MatrixXd centred(static_cast<Eigen::Index>(n), 3);
  for (std::size_t i = 0; i < n; ++i) {
    centred.row(static_cast<Eigen::Index>(i)) = (c[i].p_cam_mm - centroid).transpose();
  }
  const Eigen::Vector3d s = Eigen::JacobiSVD<Eigen::MatrixXd>(centred).singularValues();
  if (s(1) < options.min_line_ratio * s(0)) {
    throw Error("SPAAM: the " + std::to_string(n) +
                " points lie on (nearly) one line (the cloud's width is " +
                fixed(100.0 * s(1) / s(0), 2) +
                " % of its length): move your head sideways and up and down as well as "
                "nearer and farther, so that the points spread in every direction");
  }
  if (s(2) < options.min_plane_ratio * s(0)) {
    throw Error("SPAAM: the " + std::to_string(n) +
                " points lie in (nearly) one plane (the cloud's thickness is " +
                fixed(100.0 * s(2) / s(0), 2) +
                " % of its extent): vary your head position in all three directions "
                "(sideways, up and down, nearer and farther) between alignments");
  }

  Eigen::Vector2d mean_px = Eigen::Vector2d::Zero();
  for (const auto& k : c) mean_px += k.display_px;
  mean_px /= static_cast<double>(n);
  double px_spread = 0.0;
  for (const auto& k : c) px_spread = std::max(px_spread, (k.display_px - mean_px).norm());
  if (px_spread < 1.0) {
    throw Error("SPAAM: every alignment used the same crosshair pixel (" + fixed(mean_px.x(), 1) +
                ", " + fixed(mean_px.y(), 1) +
                "): show the crosshair at different places across the display");
  }
}

}  // namespace

ProjectionDecomposition decompose_projection(const Matrix34& P) {
  const Eigen::Matrix3d M = P.leftCols<3>();
  if (!M.allFinite() || std::abs(M.determinant()) <= 1e-12 * std::pow(M.norm(), 3)) {
    throw Error("decompose_projection: the left 3×3 block of P is singular (not a camera)");
  }
  // RQ from QR: with E the row-reversing permutation, (E M)ᵀ = Q U gives
  // M = (E Uᵀ E)(E Qᵀ), upper triangular times orthogonal.
  Eigen::Matrix3d E = Eigen::Matrix3d::Zero();
  E(0, 2) = E(1, 1) = E(2, 0) = 1.0;
  const Eigen::HouseholderQR<Eigen::Matrix3d> qr((E * M).transpose());
  const Eigen::Matrix3d Q = qr.householderQ();
  const Eigen::Matrix3d U = qr.matrixQR().triangularView<Eigen::Upper>();
  Eigen::Matrix3d K = E * U.transpose() * E;
  Eigen::Matrix3d R = E * Q.transpose();
  // Make K's diagonal positive: K D and D R with D = D⁻¹ a diagonal of signs.
  const Eigen::Vector3d signs(K(0, 0) < 0 ? -1.0 : 1.0, K(1, 1) < 0 ? -1.0 : 1.0,
                              K(2, 2) < 0 ? -1.0 : 1.0);
  K = K * signs.asDiagonal();
  R = signs.asDiagonal() * R;
  ProjectionDecomposition out;
  if (R.determinant() < 0.0) {
    // Flipping the first row of R and the first column of K keeps their product.
    out.mirrored = true;
    R.row(0) *= -1.0;
    K.col(0) *= -1.0;
  }
  const double lambda = K(2, 2);
  const Eigen::Vector3d t = K.inverse() * P.col(3);
  out.K = K / lambda;
  out.T = make_rigid(R, t);
  return out;
}

SpaamResult solve_spaam(std::span<const SpaamCorrespondence> correspondences,
                        const SpaamOptions& options) {
  check_geometry(correspondences, options);
  const std::size_t n = correspondences.size();

  std::vector<Eigen::Vector3d> points(n);
  std::vector<Eigen::Vector2d> pixels(n);
  for (std::size_t i = 0; i < n; ++i) {
    points[i] = correspondences[i].p_cam_mm;
    pixels[i] = correspondences[i].display_px;
  }
  const Eigen::Matrix4d T3 = normalising_transform<3>(points);
  const Eigen::Matrix3d T2 = normalising_transform<2>(pixels);
  std::vector<Eigen::Vector4d> X(n);
  std::vector<Eigen::Vector2d> x(n);
  for (std::size_t i = 0; i < n; ++i) {
    X[i] = T3 * points[i].homogeneous();
    x[i] = (T2 * pixels[i].homogeneous()).head<2>();
  }

  // DLT: u = p1·X / p3·X and v = p2·X / p3·X give two linear equations per point in the
  // 12 entries of P̃; the solution is A's right singular vector of the smallest value.
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(2 * static_cast<Eigen::Index>(n), 12);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Index row = 2 * static_cast<Eigen::Index>(i);
    A.block<1, 4>(row, 0) = X[i].transpose();
    A.block<1, 4>(row, 8) = -x[i].x() * X[i].transpose();
    A.block<1, 4>(row + 1, 4) = X[i].transpose();
    A.block<1, 4>(row + 1, 8) = -x[i].y() * X[i].transpose();
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Eigen::VectorXd& sv = svd.singularValues();
  // A unique projection (up to scale) leaves one null direction: the second-smallest
  // singular value must be clearly above 0. In normalised coordinates A's entries are of
  // order 1, so 1e-6 of the largest is exact degeneracy, not noise.
  if (sv(10) < 1e-6 * sv(0)) {
    int rank = 0;
    for (Eigen::Index k = 0; k < sv.size(); ++k) rank += sv(k) >= 1e-6 * sv(0) ? 1 : 0;
    throw Error("SPAAM: the alignments do not determine a projection (the DLT system has rank " +
                std::to_string(rank) +
                " where 11 is needed): add alignments at other crosshair positions and from "
                "other head positions");
  }
  Vector12 p = svd.matrixV().col(11);
  SpaamResult result;
  {
    const Eigen::VectorXd r0 = residuals(p, X, x, nullptr);
    result.dlt_rms_px = rms_of(r0) / T2(0, 0);  // T2 scales pixels uniformly by T2(0,0)
  }

  // Levenberg–Marquardt on P̃ with residuals in normalised display coordinates, which
  // are display pixels times one constant, so the minimum is the pixel least squares.
  // P is defined up to scale; that direction of the Jacobian is null, and the damping
  // keeps the normal equations solvable along it; ‖p‖ is reset to 1 after every step.
  Eigen::MatrixXd J;
  Eigen::VectorXd r = residuals(p, X, x, &J);
  double cost = r.squaredNorm();
  Eigen::Matrix<double, 12, 12> H = J.transpose() * J;
  double lambda = 1e-3 * H.diagonal().maxCoeff();
  int iteration = 0;
  for (; iteration < options.max_iterations && cost > 0.0; ++iteration) {
    H = J.transpose() * J;
    const Vector12 g = J.transpose() * r;
    bool accepted = false;
    double improvement = 0.0;
    // Raise the damping until a step lowers the cost, at most by 10^10 overall.
    for (int attempt = 0; attempt < 10 && !accepted; ++attempt) {
      Eigen::Matrix<double, 12, 12> damped = H;
      damped.diagonal() += lambda * (H.diagonal().array() + 1e-12).matrix();
      Vector12 candidate = p - damped.ldlt().solve(g);
      candidate.normalize();
      Eigen::MatrixXd J_candidate;
      const Eigen::VectorXd r_candidate = residuals(candidate, X, x, &J_candidate);
      const double candidate_cost = r_candidate.squaredNorm();
      if (std::isfinite(candidate_cost) && candidate_cost < cost) {
        improvement = (cost - candidate_cost) / cost;
        p = candidate;
        r = r_candidate;
        J = J_candidate;
        cost = candidate_cost;
        lambda = std::max(lambda / 10.0, 1e-15);
        accepted = true;
      } else {
        lambda *= 10.0;
      }
    }
    if (!accepted || improvement < 1e-12) break;
  }
  result.iterations = iteration;

  // Back to pixels and millimetres: P = T2⁻¹ P̃ T3.
  Matrix34 P = T2.inverse() * to_matrix(p) * T3;
  // The sign that puts the points in front of the eye; the DLT's null vector has either.
  int in_front = 0;
  for (const auto& point : points) in_front += (P.row(2).dot(point.homogeneous()) > 0.0) ? 1 : -1;
  if (in_front < 0) P = -P;

  const ProjectionDecomposition d = decompose_projection(P);
  P = d.K * d.T.topRows<3>();  // the same P, scaled to K(2,2) = 1
  result.P_display_cam = P;
  result.K_display = d.K;
  result.T_eye_cam = d.T;
  result.mirrored = d.mirrored;

  const double focal = 0.5 * (std::abs(d.K(0, 0)) + std::abs(d.K(1, 1)));
  std::string behind;
  double sum_px = 0.0, sum_mm = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d q = P * points[i].homogeneous();
    if (!(q.z() > 0.0)) {
      behind += (behind.empty() ? "" : ", ") + std::to_string(i + 1);
      continue;
    }
    const Eigen::Vector2d e = q.hnormalized() - pixels[i];
    result.residual_px.push_back(e);
    result.residual_norm_px.push_back(e.norm());
    result.depth_mm.push_back(q.z());
    result.residual_mm.push_back(e.norm() * q.z() / focal);
    sum_px += e.squaredNorm();
    sum_mm += result.residual_mm.back() * result.residual_mm.back();
  }
  if (!behind.empty()) {
    throw Error("SPAAM: the fitted projection puts alignment(s) " + behind +
                " behind the eye, so the alignments contradict each other (a wrong "
                "confirmation, or points not in tracking-camera coordinates): redo them");
  }
  result.rms_px = std::sqrt(sum_px / static_cast<double>(n));
  result.rms_mm = std::sqrt(sum_mm / static_cast<double>(n));
  result.max_px = *std::max_element(result.residual_norm_px.begin(), result.residual_norm_px.end());
  result.max_mm = *std::max_element(result.residual_mm.begin(), result.residual_mm.end());
  result.working_distance_mm = median(result.depth_mm);
  return result;
}

}  // namespace ostd::model
