// The eye ← camera transform over many view pairs (Eq. 6–7 combined robustly) and the
// scale factor over many width measurements (Eq. 8), on simulated rigs with a known
// truth. Poses carry realistic noise: the target's corners are projected through each
// camera, Gaussian noise of 0.2 px is added, and the pose is solved from them with
// OpenCV's solvePnP as the tracker does; OpenCV is used only to make that test data.
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>

#include "daemon/common/error.hpp"
#include "daemon/model/calibration.hpp"
#include "daemon/model/camera.hpp"
#include "daemon/model/eye_calibration.hpp"
#include "daemon/model/eye_camera_solver.hpp"
#include "daemon/model/transform.hpp"

namespace ostd::model {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

Eigen::Matrix3d rotation(double angle, const Eigen::Vector3d& axis) {
  return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
}

double angle_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a * b.transpose()).angle() / kDeg;
}

double translation_error(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  return (a.topRightCorner<3, 1>() - b.topRightCorner<3, 1>()).norm();
}

// The truth: a real rotation (3° about an oblique axis) and Table 1's translation. Its
// inverse, what an inverted eye←camera convention would return, has the translation
// −Rᵀt, 246 mm away from t, and the opposite rotation, 6° away.
const Eigen::Matrix4d kTruth =
    make_rigid(rotation(3.0 * kDeg, {1.0, 2.0, -1.0}), Eigen::Vector3d(-121.241, 2.0144, -20.8211));

// Two different cameras: the tracking camera with Table 1's intrinsics (without the skew,
// which solvePnP ignores) and a virtual-eye camera of another focal length and centre.
const Intrinsics kCam{520.7812, 520.6107, 330.9274, 237.5057, 0.0};
const Intrinsics kEye{610.0, 612.0, 318.0, 244.0, 0.0};

// Planar target points in the marker frame (mm): the 50 mm marker's four corners in
// ArUco's order, or a 9×6 checkerboard of 20 mm squares.
std::vector<Eigen::Vector3d> marker_corners() {
  const double h = 25.0;
  return {{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
}
std::vector<Eigen::Vector3d> board_corners() {
  std::vector<Eigen::Vector3d> points;
  for (int r = 0; r < 6; ++r) {
    for (int c = 0; c < 9; ++c) points.emplace_back((c - 4) * 20.0, (2.5 - r) * 20.0, 0.0);
  }
  return points;
}

// The pose a camera measures: corners projected, 0.2 px Gaussian noise added, solvePnP.
Eigen::Matrix4d measured_pose(const Intrinsics& K, const Eigen::Matrix4d& T_truth,
                              const std::vector<Eigen::Vector3d>& target, double noise_px,
                              std::mt19937& rng) {
  std::normal_distribution<double> noise(0.0, noise_px);
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (const Eigen::Vector3d& p : target) {
    const Eigen::Vector2d uv = project(K, T_truth, p);
    object.emplace_back(p.x(), p.y(), p.z());
    // One statement per draw: see random_marker_pose.
    const double dv = noise(rng);
    const double du = noise(rng);
    image.emplace_back(uv.x() + du, uv.y() + dv);
  }
  const cv::Matx33d camera(K.fx, 0, K.cx, 0, K.fy, K.cy, 0, 0, 1);
  cv::Vec3d rvec, tvec;
  const int method = target.size() == 4 ? cv::SOLVEPNP_IPPE_SQUARE : cv::SOLVEPNP_IPPE;
  cv::solvePnP(object, image, camera, cv::noArray(), rvec, tvec, false, method);
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  Eigen::Matrix3d Re;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) Re(r, c) = R(r, c);
  }
  return make_rigid(Re, Eigen::Vector3d(tvec[0], tvec[1], tvec[2]));
}

// A marker facing the camera (its z towards it) 300–450 mm away, tilted up to ±20°,
// placed so that both cameras see it: the camera sits 121 mm to the left of the eye
// (x_eye ≈ x_cam − 121), so the marker is to the camera's right.
//
// Every random number is drawn in a statement of its own, in a fixed order. C++ leaves
// the order in which a call's arguments are evaluated unspecified, and GCC evaluates
// them right to left on amd64 and left to right on arm64: with the draws inside the
// arguments (`Eigen::Vector3d(x(rng), y(rng), z(rng))`) the same seed made other scenes
// on arm64, in which one good pair of RejectsOutlierPairs lay 1.69° off (the limit on
// that data: 0.88°), a tail pair of the kind the solver drops by design (about 3 %,
// EyeCameraSolverOptions). The order here is the one amd64 used, so the figures measured
// there hold; arm64 now makes the same poses to within about 1e-10 (its fused
// multiply-adds), far below every margin of these tests.
Eigen::Matrix4d random_marker_pose(std::mt19937& rng) {
  std::uniform_real_distribution<double> tilt(-20.0 * kDeg, 20.0 * kDeg);
  std::uniform_real_distribution<double> x(50.0, 130.0), y(-50.0, 50.0), z(300.0, 450.0);
  const Eigen::Matrix3d facing = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
  const double about_z = tilt(rng);
  const double about_y = tilt(rng);
  const double about_x = tilt(rng);
  const Eigen::Matrix3d R = rotation(about_x, Eigen::Vector3d::UnitX()) *
                            rotation(about_y, Eigen::Vector3d::UnitY()) *
                            rotation(about_z, Eigen::Vector3d::UnitZ()) * facing;
  const double pz = z(rng);
  const double py = y(rng);
  const double px = x(rng);
  return make_rigid(R, Eigen::Vector3d(px, py, pz));
}

std::vector<EyeCameraPair> simulate_pairs(int count, const std::vector<Eigen::Vector3d>& target,
                                          double noise_px, unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<EyeCameraPair> pairs;
  for (int i = 0; i < count; ++i) {
    const Eigen::Matrix4d T_cam_marker = random_marker_pose(rng);
    const Eigen::Matrix4d T_eye_marker = kTruth * T_cam_marker;
    pairs.push_back({measured_pose(kEye, T_eye_marker, target, noise_px, rng),
                     measured_pose(kCam, T_cam_marker, target, noise_px, rng)});
  }
  return pairs;
}

TEST(EyeCameraSolver, RecoversTheTruthExactlyFromNoiselessPairs) {
  std::mt19937 rng(7);
  std::vector<EyeCameraPair> pairs;
  for (int i = 0; i < 10; ++i) {
    const Eigen::Matrix4d T_cam_marker = random_marker_pose(rng);
    pairs.push_back({kTruth * T_cam_marker, T_cam_marker});
  }
  const EyeCameraEstimate e = solve_eye_camera(pairs);
  EXPECT_LT(angle_deg(e.T_eye_cam.topLeftCorner<3, 3>(), kTruth.topLeftCorner<3, 3>()), 1e-7);
  EXPECT_LT(translation_error(e.T_eye_cam, kTruth), 1e-9);
  EXPECT_EQ(e.inliers, 10u);
  EXPECT_TRUE(e.rejected_pairs.empty());
  EXPECT_LT(e.rotation_rms_deg, 1e-7);
  EXPECT_LT(e.translation_rms_mm, 1e-9);
  // The data tells the conventions apart: the inverse is far from the truth.
  EXPECT_GT(translation_error(invert_rigid(kTruth), kTruth), 240.0);
  EXPECT_GT(translation_error(invert_rigid(e.T_eye_cam), kTruth), 240.0);
}

// 40 marker pairs with 0.2 px corner noise. A 50 mm marker at 300–450 mm spans 60–90 px,
// and a tilt of δ moves its corners by only ~f L² δ / (4 Z²) ≈ 2–3 px per radian, so each
// pose's rotation is uncertain by ~1°, and the pair's Eq. 7 rotation (two such poses) by
// 1–2° (per-pair RMS measured: 1.1–2.1°). Averaging 40 pairs divides that by √40 ≈ 6,
// ~0.3°; the translation inherits it times the ~400 mm lever arm, ~2 mm. Measured over
// seeds 1–20: at most 0.57° and 3.8 mm, and at least 36 of 40 pairs kept (the tail of
// the marker's pose error loses a few). Tolerances 1.2° and 8 mm, twice the worst seen;
// the inverted convention is 246 mm off.
TEST(EyeCameraSolver, RecoversTheTruthFromNoisyMarkerPairs) {
  for (unsigned seed : {1u, 2u, 3u}) {
    const std::vector<EyeCameraPair> pairs = simulate_pairs(40, marker_corners(), 0.2, seed);
    const EyeCameraEstimate e = solve_eye_camera(pairs);
    const double rot = angle_deg(e.T_eye_cam.topLeftCorner<3, 3>(), kTruth.topLeftCorner<3, 3>());
    const double trans = translation_error(e.T_eye_cam, kTruth);
    std::printf(
        "marker pairs, seed %u: rotation error %.3f deg, translation error %.2f mm, "
        "per-pair RMS %.2f deg / %.2f mm, %zu of 40 kept\n",
        seed, rot, trans, e.rotation_rms_deg, e.translation_rms_mm, e.inliers);
    EXPECT_LT(rot, 1.2);
    EXPECT_LT(trans, 8.0);
    EXPECT_GE(e.inliers, 34u);
    EXPECT_GT(translation_error(e.T_eye_cam, invert_rigid(kTruth)), 200.0);
  }
}

// The checkerboard's 54 corners over 160 × 100 mm fix each pose far better than the four
// corners of a 50 mm marker (per-pair RMS 0.2–0.4° against 1–2°). Measured over seeds
// 1–20 with 15 pairs: at most 0.14° and 0.92 mm; tolerances 0.3° and 2 mm. The seed used
// here measures 0.03° and 0.17 mm.
TEST(EyeCameraSolver, ABoardTargetGivesATighterResult) {
  const std::vector<EyeCameraPair> pairs = simulate_pairs(15, board_corners(), 0.2, 11);
  const EyeCameraEstimate e = solve_eye_camera(pairs);
  const double rot = angle_deg(e.T_eye_cam.topLeftCorner<3, 3>(), kTruth.topLeftCorner<3, 3>());
  const double trans = translation_error(e.T_eye_cam, kTruth);
  std::printf(
      "board pairs: rotation error %.4f deg, translation error %.3f mm, per-pair RMS "
      "%.3f deg / %.3f mm\n",
      rot, trans, e.rotation_rms_deg, e.translation_rms_mm);
  EXPECT_LT(rot, 0.3);
  EXPECT_LT(trans, 2.0);
}

// Wrong pairs — the eye's view of one moment matched with the camera's view of another
// (a file-name mismatch), a pose with its translation 40 mm off (a misdetection) and an
// eye pose turned by 15° (the flipped solution of the planar ambiguity) — are rejected,
// and the result stays as good as without them; a plain mean is dragged off. With seed 5
// the margins are wide on every architecture (the data is the same: random_marker_pose):
// the 30 good pairs deviate by at most 0.93° and 0.63 mm, under the solver's limits of
// 1.39° (median + 5 robust σ) and 2 mm (the floor); the wrong ones by at least 14.7° or
// 39.9 mm.
TEST(EyeCameraSolver, RejectsOutlierPairs) {
  std::vector<EyeCameraPair> pairs = simulate_pairs(30, board_corners(), 0.2, 5);
  const std::size_t first_bad = pairs.size();
  pairs.push_back({pairs[0].T_eye_marker, pairs[7].T_cam_marker});
  pairs.push_back({pairs[1].T_eye_marker, pairs[2].T_cam_marker});
  EyeCameraPair shifted = pairs[3];
  shifted.T_eye_marker(0, 3) += 40.0;
  pairs.push_back(shifted);
  EyeCameraPair turned = pairs[4];
  turned.T_eye_marker.topLeftCorner<3, 3>() =
      rotation(15.0 * kDeg, {0.0, 1.0, 0.2}) * turned.T_eye_marker.topLeftCorner<3, 3>();
  pairs.push_back(turned);

  const EyeCameraEstimate e = solve_eye_camera(pairs);
  const std::vector<std::size_t> expected = {first_bad, first_bad + 1, first_bad + 2,
                                             first_bad + 3};
  EXPECT_EQ(e.rejected_pairs, expected);
  EXPECT_EQ(e.inliers, 30u);
  for (std::size_t i : expected) EXPECT_TRUE(e.rejected[i]);
  const double rot = angle_deg(e.T_eye_cam.topLeftCorner<3, 3>(), kTruth.topLeftCorner<3, 3>());
  const double trans = translation_error(e.T_eye_cam, kTruth);
  std::printf("with 4 outliers: rotation error %.4f deg, translation error %.3f mm\n", rot, trans);
  EXPECT_LT(rot, 0.1);
  EXPECT_LT(trans, 1.0);
  // The outliers show in their deviations, far above the kept pairs' RMS.
  for (std::size_t i : expected) {
    EXPECT_GT(std::max(e.rotation_deviation_deg[i] / e.rotation_rms_deg,
                       e.translation_deviation_mm[i] / e.translation_rms_mm),
              5.0);
  }

  // What a plain mean of the per-pair translations gives: several mm off.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const EyeCameraPair& p : pairs) {
    mean += compute_T_eye_cam(p.T_eye_marker, p.T_cam_marker).topRightCorner<3, 1>();
  }
  mean /= static_cast<double>(pairs.size());
  EXPECT_GT((mean - kTruth.topRightCorner<3, 1>()).norm(), 3.0);
}

// Rotations spread symmetrically about R0 (±50° about three axes): their element-wise mean
// is not a rotation at all (its columns shrink to cos 50° ≈ 0.64 along the spread), while
// the quaternion average is R0 exactly. Negating some quaternions (q and −q are the
// same rotation) must not change it.
TEST(RotationAverage, IsARotationWhereTheElementwiseMeanIsNot) {
  const Eigen::Matrix3d R0 = rotation(0.7, {0.3, -1.0, 0.5});
  std::vector<Eigen::Matrix3d> rotations;
  for (const Eigen::Vector3d axis :
       {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ()}) {
    rotations.push_back(R0 * rotation(50.0 * kDeg, axis));
    rotations.push_back(R0 * rotation(-50.0 * kDeg, axis));
  }
  const Eigen::Matrix3d average = average_rotations(rotations);
  EXPECT_LT(angle_deg(average, R0), 1e-7);
  EXPECT_TRUE(is_rigid(make_rigid(average, Eigen::Vector3d::Zero())));

  Eigen::Matrix3d elementwise = Eigen::Matrix3d::Zero();
  for (const Eigen::Matrix3d& R : rotations) elementwise += R / 6.0;
  EXPECT_FALSE(is_rigid(make_rigid(elementwise, Eigen::Vector3d::Zero()), 1e-2));
  EXPECT_LT(elementwise.determinant(), 0.6);  // a rotation's is 1
  EXPECT_GT((elementwise - R0).norm(), 0.3);
}

// Three rotations about one axis at 0°, 0° and 120°: the element-wise mean is a rotation
// by 30° shrunk to 58 % of a rotation's size; the weighted average with weights 1, 1, 0
// is exactly the identity and with 0, 0, 1 exactly the 120° rotation.
TEST(RotationAverage, HonoursWeightsAndRefusesBadInput) {
  const Eigen::Vector3d axis(0.2, 0.4, 1.0);
  const std::vector<Eigen::Matrix3d> rotations = {
      Eigen::Matrix3d::Identity(), Eigen::Matrix3d::Identity(), rotation(120.0 * kDeg, axis)};
  EXPECT_LT(angle_deg(average_rotations(rotations, std::vector<double>{1, 1, 0}),
                      Eigen::Matrix3d::Identity()),
            1e-7);
  EXPECT_LT(angle_deg(average_rotations(rotations, std::vector<double>{0, 0, 1}), rotations[2]),
            1e-7);
  EXPECT_THROW(average_rotations(std::vector<Eigen::Matrix3d>{}), Error);
  EXPECT_THROW(average_rotations(rotations, std::vector<double>{1, 1}), Error);
  EXPECT_THROW(average_rotations(std::vector<Eigen::Matrix3d>{2.0 * Eigen::Matrix3d::Identity()}),
               Error);
}

TEST(GeometricMedian, StaysWithTheMajority) {
  std::vector<Eigen::Vector3d> points = {{0, 0, 0}, {1, 0, 0},     {0, 1, 0},
                                         {1, 1, 0}, {0.5, 0.5, 1}, {0.5, 0.5, -1}};
  const Eigen::Vector3d centre(0.5, 0.5, 0.0);
  EXPECT_LT((geometric_median(points) - centre).norm(), 1e-6);
  points.emplace_back(1000.0, 0.0, 0.0);
  points.emplace_back(0.0, -1000.0, 0.0);
  // The mean moves by 180 mm; the median by well under a millimetre.
  EXPECT_LT((geometric_median(points) - centre).norm(), 0.5);
  EXPECT_THROW(geometric_median(std::vector<Eigen::Vector3d>{}), Error);
}

TEST(EyeCameraSolver, RefusesNoPairsAndNonRigidPosesNamingThePair) {
  EXPECT_THROW(solve_eye_camera(std::vector<EyeCameraPair>{}), Error);
  std::vector<EyeCameraPair> pairs(3);
  pairs[2].T_cam_marker(0, 0) = 2.0;
  try {
    solve_eye_camera(pairs);
    FAIL() << "a non-rigid pose was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("pair 2"), std::string::npos) << e.what();
  }
}

// Eq. 8 over many measurements: the eye-image width of a 50 mm marker edge at 400 mm
// through Table 1's camera is ~65 px; the OSTD-screen width is that over Table 1's scale.
// Widths read with 0.3 px noise and one misread of each; the robust means recover the
// scale within 0.5 % (0.3 px noise on 20 readings of 65 px is ±0.1 %; 14 px on the screen
// with 0.1 px noise over 5 readings ±0.3 %), and the misreads are rejected.
TEST(ScaleFactor, RobustOverManyWidthsAndRecoversTable1Scale) {
  const double table1_scale = 4.71428;
  const double w_eu_truth = projected_edge_width(
      kCam, make_rigid(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 400)), {-25, 25, 0},
      {25, 25, 0});
  const double w_ou_truth = w_eu_truth / table1_scale;
  std::mt19937 rng(3);
  std::normal_distribution<double> eye_noise(0.0, 0.3), screen_noise(0.0, 0.1);
  std::vector<double> w_eu, w_ou;
  for (int i = 0; i < 20; ++i) w_eu.push_back(w_eu_truth + eye_noise(rng));
  w_eu.push_back(w_eu_truth * 1.5);
  for (int i = 0; i < 5; ++i) w_ou.push_back(w_ou_truth + screen_noise(rng));
  w_ou.push_back(w_ou_truth * 0.5);
  const ScaleEstimate s = estimate_scale_factor(w_eu, w_ou);
  std::printf("scale factor %.5f (truth %.5f), W_eu %.3f ± %.3f px, W_ou %.3f ± %.3f px\n",
              s.scale_factor, table1_scale, s.w_eu_px.value, s.w_eu_px.spread, s.w_ou_px.value,
              s.w_ou_px.spread);
  EXPECT_NEAR(s.scale_factor, table1_scale, 0.005 * table1_scale);
  EXPECT_TRUE(s.w_eu_px.rejected.back());
  EXPECT_TRUE(s.w_ou_px.rejected.back());
  EXPECT_EQ(s.w_eu_px.inliers, 20u);
  EXPECT_EQ(s.w_ou_px.inliers, 5u);
  // A single reading of each is Eq. 8 itself.
  EXPECT_DOUBLE_EQ(
      estimate_scale_factor(std::vector<double>{66.0}, std::vector<double>{14.0}).scale_factor,
      66.0 / 14.0);
  EXPECT_THROW(estimate_scale_factor(std::vector<double>{}, std::vector<double>{14.0}), Error);
  EXPECT_THROW(estimate_scale_factor(std::vector<double>{66.0}, std::vector<double>{0.0}), Error);
}

// The output is the calibration Eq. 11 uses: the camera's intrinsics, the solved
// T_eye_cam and scale, and no measured projection (which would override K_c M').
TEST(MakeEyeCalibration, GivesTheCalibrationOfEq11) {
  Calibration camera;
  camera.camera = {520.7812, 520.6107, 330.9274, 237.5057, -0.1944};
  camera.P_display_cam = Eigen::Matrix<double, 3, 4>::Ones();
  const Calibration c = make_eye_calibration(camera, kTruth, 4.71428);
  EXPECT_FALSE(c.P_display_cam.has_value());
  EXPECT_EQ(c.T_eye_cam, kTruth);
  EXPECT_EQ(c.scale_factor, 4.71428);
  EXPECT_EQ(c.camera.skew, -0.1944);
  const Eigen::Matrix4d T_cam_marker =
      make_rigid(rotation(0.2, {1, 0, 0}), Eigen::Vector3d(10.0, -20.0, 400.0));
  Eigen::Matrix4d M_prime = kTruth * T_cam_marker;  // Eq. 9
  M_prime(2, 3) = 400.0 * 4.71428;                  // Eq. 10
  const Eigen::Matrix<double, 3, 4> expected = camera.camera.K() * M_prime.topRows<3>();
  EXPECT_TRUE(display_projection(c, T_cam_marker).isApprox(expected, 1e-12));
  EXPECT_THROW(make_eye_calibration(camera, 2.0 * kTruth, 4.7), Error);
  EXPECT_THROW(make_eye_calibration(camera, kTruth, -1.0), Error);
}

}  // namespace
}  // namespace ostd::model
