#pragma once
// SPAAM, the single point active alignment method (Tuceryan and Navab 2000), for a human
// eye behind the optics instead of the paper's virtual-eye camera: the user lines up a
// crosshair drawn at a known display pixel with a known point on the marker and confirms;
// each confirmation gives one correspondence between a point in tracking-camera
// coordinates (mm) and a display pixel. The camera and the display are rigid to each
// other, so all correspondences share one 3×4 projection, display pixels ← camera mm,
// which Calibration::P_display_cam holds and which replaces K_c M' of Eq. 11.
// Conventions: see transform.hpp (T_a_b maps b into a; millimetres, radians).
#include <cstddef>
#include <span>
#include <vector>

#include <Eigen/Core>

namespace ostd::model {

struct SpaamCorrespondence {
  Eigen::Vector3d p_cam_mm = Eigen::Vector3d::Zero();    // the aligned point, camera coordinates
  Eigen::Vector2d display_px = Eigen::Vector2d::Zero();  // the crosshair's display pixel
};

struct SpaamOptions {
  // Fewer depths than this spread, (max z − min z) / median z in the tracking camera,
  // leave focal length and eye distance nearly interchangeable: a projection fitted to
  // points at one depth has no reason to be right at another. 10 % is 40 mm at the
  // paper's 400 mm, what a seated user reaches by leaning in and out.
  double min_depth_spread = 0.10;
  // The centred point cloud's singular values s0 ≥ s1 ≥ s2 (its extent along its three
  // principal axes): s1 / s0 below this is a line, s2 / s0 a plane. A DLT needs points
  // off every plane; at 2 % of a 100 mm cloud the thickness is 2 mm, about what the
  // alignment error itself is, so thinner clouds no longer pin down the projection.
  double min_line_ratio = 0.02;
  double min_plane_ratio = 0.02;
  // Levenberg–Marquardt stops after this many iterations or when an accepted step lowers
  // the cost by less than a relative 1e-12 (far below what click noise can resolve).
  int max_iterations = 100;
};

struct SpaamResult {
  // Display pixels ← camera mm, scaled so that K_display(2,2) = 1 and every point's
  // third component (its depth in front of the eye, mm) is positive.
  Eigen::Matrix<double, 3, 4> P_display_cam = Eigen::Matrix<double, 3, 4>::Zero();
  // P = K_display [R t] with T_eye_cam = [R t]: the display's intrinsics as the eye sees
  // its virtual image (upper triangular, K(2,2) = 1) and the eye's pose, det R = +1.
  Eigen::Matrix3d K_display = Eigen::Matrix3d::Identity();
  Eigen::Matrix4d T_eye_cam = Eigen::Matrix4d::Identity();
  // The eye sees the display's picture left-right mirrored (an odd number of mirrors in
  // the optics): no rotation with det +1 and a K with a positive diagonal give P, so
  // K_display(0,0) is negative. False for the usual optics.
  bool mirrored = false;
  // Per correspondence, in input order: predicted − measured display pixel, its length,
  // and that length in mm at the point's depth in front of the eye (px × depth / focal).
  std::vector<Eigen::Vector2d> residual_px;
  std::vector<double> residual_norm_px;
  std::vector<double> residual_mm;
  std::vector<double> depth_mm;  // each point's depth in front of the eye
  double rms_px = 0.0, max_px = 0.0;
  double rms_mm = 0.0, max_mm = 0.0;
  double dlt_rms_px = 0.0;           // before the non-linear refinement, for the report
  double working_distance_mm = 0.0;  // median depth in front of the eye
  int iterations = 0;                // Levenberg–Marquardt iterations taken
};

// Normalised DLT (Hartley: each point set moved to its centroid and scaled to a mean
// distance of √3 resp. √2, which makes the linear system well conditioned in any units),
// then Levenberg–Marquardt on the 12 entries of P, minimising the display-pixel
// reprojection error, then the RQ decomposition of P. Refuses, with an ostd::Error that
// says what to do: fewer than 6 correspondences, non-finite values, points not in front
// of the tracking camera, points at (nearly) one depth, (nearly) collinear or coplanar
// points, one crosshair pixel for all, a rank-deficient DLT system, and a fit that puts
// some of the points behind the eye.
SpaamResult solve_spaam(std::span<const SpaamCorrespondence> correspondences,
                        const SpaamOptions& options = {});

struct ProjectionDecomposition {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();  // upper triangular, K(2,2) = 1
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();  // rigid, det R = +1
  bool mirrored = false;                            // K(0,0) < 0, see SpaamResult
};

// P = λ K [R t] for some λ > 0 (the caller chooses P's sign: the one with positive
// depths). RQ decomposition of P's left 3×3 block with K's diagonal made positive; when
// that leaves det R = −1, the x axis is flipped (K(0,0) < 0, mirrored). Throws
// ostd::Error when the left block is singular (all rays through one line: not a camera).
ProjectionDecomposition decompose_projection(const Eigen::Matrix<double, 3, 4>& P);

}  // namespace ostd::model
