#pragma once
// The paper's geometry calibration (section 4.3) over many views instead of one: the
// eye ← camera transform of Eq. 6–7 from every pair of simultaneous views of the target,
// combined robustly, and the scale factor of Eq. 8 from many edge-width measurements.
// Conventions: see transform.hpp (T_a_b maps b into a; millimetres, radians).
#include <cstddef>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "daemon/model/calibration.hpp"

namespace ostd::model {

// One moment at which the eye (the "virtual eye" camera behind the optics) and the
// tracking camera both saw the target: its pose in each.
struct EyeCameraPair {
  Eigen::Matrix4d T_eye_marker = Eigen::Matrix4d::Identity();
  Eigen::Matrix4d T_cam_marker = Eigen::Matrix4d::Identity();
};

struct EyeCameraSolverOptions {
  // A pair is an outlier when its deviation from the combined result exceeds the median
  // deviation by this many robust standard deviations (1.4826 × the median absolute
  // deviation). Iglewicz and Hoaglin's 3.5 suits Gaussian errors, but the pose of a
  // square marker has heavy tails (the two-fold planar ambiguity of IPPE lets a noisy
  // view settle a few degrees off), and 3.5 drops ~10 % of good marker pairs; at 5 about
  // 3 % go, the average is as accurate, and a wrong pair (a mismatched file, a flipped
  // pose: tens of robust sigmas) is still caught.
  double outlier_sigmas = 5.0;
  // Deviations below these floors are never outliers. Without them, noise-free or nearly
  // noise-free pairs (a MAD of ~0) would make every tiny deviation "many sigmas". The
  // floors are well under what a wrongly detected or wrongly paired view produces
  // (degrees and centimetres) and above what corner noise of a few tenths of a pixel
  // produces on a 50 mm marker at 300–500 mm (~0.1° and ~1 mm per pair).
  double min_outlier_rotation_deg = 0.25;
  double min_outlier_translation_mm = 2.0;
};

struct EyeCameraEstimate {
  Eigen::Matrix4d T_eye_cam = Eigen::Matrix4d::Identity();
  // Per pair, in input order (rejected pairs included):
  //  - the angle between the pair's own Eq. 7 rotation and the combined rotation, degrees;
  //  - the distance between the translation the pair implies with the combined rotation,
  //    t_eye_marker − R t_cam_marker, and the combined translation, millimetres.
  std::vector<double> rotation_deviation_deg;
  std::vector<double> translation_deviation_mm;
  std::vector<bool> rejected;
  std::vector<std::size_t> rejected_pairs;  // indices of the rejected pairs
  // Root mean square of the deviations over the pairs that were kept.
  double rotation_rms_deg = 0.0;
  double translation_rms_mm = 0.0;
  std::size_t inliers = 0;
};

// The rotation closest to all `rotations` in the sense of Markley, Cheng, Crassidis and
// Oshman (2007): the unit quaternion that maximises Σ w_i (q_i · q)², i.e. the
// eigenvector of Σ w_i q_i q_iᵀ with the largest eigenvalue. It is a true rotation,
// independent of the sign of each q_i, and unlike an element-wise mean of matrices it
// does not shrink towards a non-rotation when the inputs disagree. `weights` is either
// empty (all 1) or one non-negative weight per rotation. Throws ostd::Error for no
// rotations, a non-rotation input or weights that do not fit.
Eigen::Matrix3d average_rotations(std::span<const Eigen::Matrix3d> rotations,
                                  std::span<const double> weights = {});

// The point minimising the sum of Euclidean distances to `points` (Weiszfeld's
// iteration): unlike the mean, a minority of far-off points moves it only a little.
// Throws ostd::Error for no points.
Eigen::Vector3d geometric_median(std::span<const Eigen::Vector3d> points);

// T_eye_cam from many pairs. Each pair gives T_eye_cam by Eq. 6–7 (compute_T_eye_cam);
// the rotations are averaged with average_rotations; each pair's translation is then
// recomputed with that averaged rotation (t_eye_marker − R t_cam_marker: a per-pair
// rotation error of δ radians would otherwise move the pair's translation by δ × the
// marker distance, ~3.5 mm per 0.5° at 400 mm) and combined by their geometric median.
// Pairs whose rotation or translation deviation is an outlier (see the options) are
// dropped and the combination repeated until the set of kept pairs no longer changes.
// With fewer than three pairs there is no majority to judge by, so nothing is rejected.
// Throws ostd::Error for no pairs or a non-rigid pose (naming the pair).
EyeCameraEstimate solve_eye_camera(std::span<const EyeCameraPair> pairs,
                                   const EyeCameraSolverOptions& options = {});

struct RobustMean {
  double value = 0.0;          // the mean of the kept samples
  double spread = 0.0;         // their standard deviation (0 for one sample)
  std::vector<bool> rejected;  // per sample, in input order
  std::size_t inliers = 0;
};

// The mean of `samples` after dropping those more than `outlier_sigmas` robust standard
// deviations (1.4826 × MAD) from the median, and never those within `min_outlier`
// of it. Throws ostd::Error for no samples or a non-finite one.
RobustMean robust_mean(std::span<const double> samples, double outlier_sigmas = 3.5,
                       double min_outlier = 0.0);

struct ScaleEstimate {
  double scale_factor = 1.0;  // Eq. 8: W_eu / W_ou
  RobustMean w_eu_px;         // the edge on the virtual-eye image
  RobustMean w_ou_px;         // the same edge on the OSTD screen
};

// Eq. 8 from several measurements of each width (pixels): every W_eu is a marker edge
// measured on a virtual-eye image, every W_ou the same edge on the OSTD screen. Each set
// is averaged with robust_mean (outliers beyond 3.5 robust sigmas and 1 % of the median
// dropped: a width read off the wrong edge or a blurred view), then the ratio is taken.
// Throws ostd::Error for an empty set or a width that is not finite and > 0.
ScaleEstimate estimate_scale_factor(std::span<const double> w_eu_px,
                                    std::span<const double> w_ou_px);

// The complete calibration Eq. 11 needs: the tracking camera's intrinsics, distortion,
// image and display size from `camera` (K_e = K_c, the paper's same-FOV assumption),
// with this T_eye_cam and scale factor. A measured P_display_cam of `camera` is cleared:
// it would replace the K_c M' that this calibration defines. Throws ostd::Error for a
// non-rigid T_eye_cam or a scale that is not finite and > 0.
Calibration make_eye_calibration(const Calibration& camera, const Eigen::Matrix4d& T_eye_cam,
                                 double scale_factor);

}  // namespace ostd::model
