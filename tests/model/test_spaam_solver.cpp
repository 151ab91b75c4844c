// SPAAM on simulated alignments with a known truth: a display projection made from a
// display intrinsic matrix K_d and an eye ← camera pose, alignments at known display
// pixels from head positions spread over depth, and click noise of 2 display pixels.
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "daemon/common/error.hpp"
#include "daemon/model/calibration.hpp"
#include "daemon/model/spaam_solver.hpp"
#include "daemon/model/transform.hpp"

namespace ostd::model {
namespace {

using Matrix34 = Eigen::Matrix<double, 3, 4>;
using ::testing::HasSubstr;

constexpr double kDeg = std::numbers::pi / 180.0;

Eigen::Matrix3d rotation(double angle, const Eigen::Vector3d& axis) {
  return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
}

double angle_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a * b.transpose()).angle() / kDeg;
}

// The 430×240 microdisplay's virtual image as the eye sees it: ~34° wide (f ≈ 700 px),
// a slight skew and a centre off the middle; the eye at the pose of the eye-camera tests
// (3° about an oblique axis, Table 1's translation).
Eigen::Matrix3d truth_K() {
  Eigen::Matrix3d K;
  K << 700.0, 0.8, 221.0, 0.0, 706.0, 114.0, 0.0, 0.0, 1.0;
  return K;
}
const Eigen::Matrix4d kTruthPose =
    make_rigid(rotation(3.0 * kDeg, {1.0, 2.0, -1.0}), Eigen::Vector3d(-121.241, 2.0144, -20.8211));
Matrix34 truth_P() {
  return truth_K() * kTruthPose.topRows<3>();
}

// `count` alignments: crosshair pixels over the display, points at 300–500 mm in front of
// the eye on the crosshair's ray (where the user's head put the marker point), expressed
// in tracking-camera coordinates; the recorded pixel carries the click noise.
std::vector<SpaamCorrespondence> simulate(int count, double noise_px, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(15.0, 415.0), v(15.0, 225.0), depth(300.0, 500.0);
  std::normal_distribution<double> noise(0.0, noise_px);
  const Eigen::Matrix4d T_cam_eye = invert_rigid(kTruthPose);
  std::vector<SpaamCorrespondence> out;
  for (int i = 0; i < count; ++i) {
    const Eigen::Vector2d px(u(rng), v(rng));
    const Eigen::Vector3d p_eye = depth(rng) * (truth_K().inverse() * px.homogeneous());
    out.push_back(
        {transform_point(T_cam_eye, p_eye), px + Eigen::Vector2d(noise(rng), noise(rng))});
  }
  return out;
}

// How far the solved projection draws points from where the truth draws them, over a
// grid through the working volume (display ±, 300–500 mm): what the user would see.
struct DrawError {
  double rms = 0, max = 0;
};
DrawError draw_error(const Matrix34& P) {
  const Eigen::Matrix4d T_cam_eye = invert_rigid(kTruthPose);
  double sum = 0.0, worst = 0.0;
  int n = 0;
  for (double u = 20; u <= 410; u += 39) {
    for (double v = 20; v <= 220; v += 40) {
      for (double z = 300; z <= 500; z += 50) {
        const Eigen::Vector3d p_eye = z * (truth_K().inverse() * Eigen::Vector3d(u, v, 1));
        const Eigen::Vector4d X = transform_point(T_cam_eye, p_eye).homogeneous();
        const double e = ((P * X).hnormalized() - Eigen::Vector2d(u, v)).norm();
        sum += e * e;
        worst = std::max(worst, e);
        ++n;
      }
    }
  }
  return {std::sqrt(sum / n), worst};
}

TEST(Spaam, RecoversProjectionIntrinsicsAndPoseFromExactAlignments) {
  const SpaamResult r = solve_spaam(simulate(12, 0.0, 1));
  EXPECT_LT(draw_error(r.P_display_cam).max, 1e-6);
  EXPECT_TRUE(r.K_display.isApprox(truth_K(), 1e-8)) << r.K_display;
  EXPECT_LT(angle_deg(r.T_eye_cam.topLeftCorner<3, 3>(), kTruthPose.topLeftCorner<3, 3>()), 1e-6);
  EXPECT_LT((r.T_eye_cam.topRightCorner<3, 1>() - kTruthPose.topRightCorner<3, 1>()).norm(), 1e-6);
  EXPECT_TRUE(is_rigid(r.T_eye_cam));
  EXPECT_FALSE(r.mirrored);
  EXPECT_LT(r.rms_px, 1e-6);
  // P is scaled to K(2,2) = 1, so it equals the truth entry by entry, not just up to scale.
  EXPECT_TRUE(r.P_display_cam.isApprox(truth_P(), 1e-8));
}

// 30 alignments with 2 px click noise per axis. The residual (a 2-D length) of a least-
// squares fit of 11 parameters to 2N = 60 numbers has an RMS of σ√2 √((2N − 11)/2N) ≈
// 2.6 px; measured over seeds 1–40: 2.1–3.0 px. What the user sees is the draw error, the
// distance between where the solved and the true projection put points of the working
// volume: measured 1.6 px RMS on average, at most 2.4 px RMS and 7.4 px at the worst grid
// point (a corner of the volume, where the fit extrapolates). Tolerances: residual RMS
// 1.5–3.5 px, draw error RMS < 3.5 px and max < 11 px. The decomposition is less
// determined than P itself: over a display ~34° wide, turning the eye by δ and moving the
// principal point by f·tan δ look alike, and the focal length trades against the eye's
// distance along the view axis. Measured at most: focal 5.2 %, eye position 19 mm,
// rotation 6.3°; tolerances 8 %, 30 mm, 9°. The inverted pose convention is 246 mm off
// and fails. (With 20 alignments these spreads roughly double: use 25 or more.)
TEST(Spaam, RecoversTheTruthFromNoisyAlignments) {
  for (unsigned seed : {1u, 2u, 3u}) {
    const SpaamResult r = solve_spaam(simulate(30, 2.0, seed));
    const DrawError d = draw_error(r.P_display_cam);
    const double focal_error = std::abs(r.K_display(0, 0) / truth_K()(0, 0) - 1.0);
    const double position_error =
        (r.T_eye_cam.topRightCorner<3, 1>() - kTruthPose.topRightCorner<3, 1>()).norm();
    const double rotation_error =
        angle_deg(r.T_eye_cam.topLeftCorner<3, 3>(), kTruthPose.topLeftCorner<3, 3>());
    std::printf(
        "spaam seed %u: residual RMS %.2f px (DLT %.2f) = %.2f mm at %.0f mm, max %.2f px;"
        " draw error RMS %.2f max %.2f px; focal %.2f %%, eye position %.1f mm, "
        "rotation %.2f deg, %d iterations\n",
        seed, r.rms_px, r.dlt_rms_px, r.rms_mm, r.working_distance_mm, r.max_px, d.rms, d.max,
        100.0 * focal_error, position_error, rotation_error, r.iterations);
    EXPECT_GT(r.rms_px, 1.5);
    EXPECT_LT(r.rms_px, 3.5);
    EXPECT_LE(r.rms_px, r.dlt_rms_px + 1e-9);  // the refinement never makes it worse
    EXPECT_LT(d.rms, 3.5);
    EXPECT_LT(d.max, 11.0);
    EXPECT_LT(focal_error, 0.08);
    EXPECT_LT(position_error, 30.0);
    EXPECT_LT(rotation_error, 9.0);
    EXPECT_GT((r.T_eye_cam.topRightCorner<3, 1>() - invert_rigid(kTruthPose).topRightCorner<3, 1>())
                  .norm(),
              200.0);
    EXPECT_TRUE(is_rigid(r.T_eye_cam));
    EXPECT_GT(r.K_display(0, 0), 0.0);
    EXPECT_GT(r.K_display(1, 1), 0.0);
    EXPECT_EQ(r.K_display(1, 0), 0.0);
    EXPECT_EQ(r.K_display(2, 0), 0.0);
    EXPECT_EQ(r.K_display(2, 1), 0.0);
  }
}

// The millimetre residual is the pixel residual scaled to the point's depth in front of
// the eye: px × depth / focal, point by point.
TEST(Spaam, ReportsResidualsInPixelsAndMillimetresPerPoint) {
  const std::vector<SpaamCorrespondence> c = simulate(15, 2.0, 9);
  const SpaamResult r = solve_spaam(c);
  ASSERT_EQ(r.residual_px.size(), c.size());
  ASSERT_EQ(r.residual_mm.size(), c.size());
  const double focal = 0.5 * (r.K_display(0, 0) + r.K_display(1, 1));
  double sum = 0.0, worst = 0.0;
  for (std::size_t i = 0; i < c.size(); ++i) {
    const Eigen::Vector3d q = r.P_display_cam * c[i].p_cam_mm.homogeneous();
    EXPECT_NEAR(r.depth_mm[i], q.z(), 1e-9);
    EXPECT_LT((r.residual_px[i] - (q.hnormalized() - c[i].display_px)).norm(), 1e-9);
    EXPECT_NEAR(r.residual_mm[i], r.residual_norm_px[i] * q.z() / focal, 1e-9);
    sum += r.residual_norm_px[i] * r.residual_norm_px[i];
    worst = std::max(worst, r.residual_norm_px[i]);
  }
  EXPECT_NEAR(r.rms_px, std::sqrt(sum / c.size()), 1e-9);
  EXPECT_EQ(r.max_px, worst);
  // 1 px at 400 mm through f ≈ 700 px is 0.57 mm; the points lie 300–500 mm away.
  EXPECT_GT(r.rms_mm / r.rms_px, 290.0 / focal);
  EXPECT_LT(r.rms_mm / r.rms_px, 510.0 / focal);
  EXPECT_NEAR(r.working_distance_mm, 400.0, 60.0);
}

// The result replaces K_c M' of Eq. 11: with it as Calibration::P_display_cam, a marker
// point lands where the truth projection puts it, for any marker pose.
TEST(Spaam, ItsProjectionDrivesTheDisplayProjection) {
  Calibration c;
  c.P_display_cam = solve_spaam(simulate(12, 0.0, 4)).P_display_cam;
  const Eigen::Matrix4d T_cam_marker =
      make_rigid(rotation(0.3, {0.2, 1.0, 0.1}), Eigen::Vector3d(110.0, 10.0, 420.0));
  const Eigen::Vector3d p_marker(12.0, -8.0, 3.0);
  const Eigen::Vector2d expected =
      (truth_P() * transform_point(T_cam_marker, p_marker).homogeneous()).hnormalized();
  EXPECT_LT((project_to_display(c, T_cam_marker, p_marker) - expected).norm(), 1e-6);
}

// Optics with a mirror show the eye the display left-right reversed: P then has no
// decomposition with det R = +1 and a positive diagonal; it is still solved exactly and
// flagged, with the flip in K_d's first column.
TEST(Spaam, AMirroredDisplayIsSolvedAndFlagged) {
  std::vector<SpaamCorrespondence> c = simulate(12, 0.0, 2);
  for (SpaamCorrespondence& k : c) k.display_px.x() = 430.0 - k.display_px.x();
  const SpaamResult r = solve_spaam(c);
  EXPECT_TRUE(r.mirrored);
  EXPECT_LT(r.K_display(0, 0), 0.0);
  EXPECT_GT(r.K_display(1, 1), 0.0);
  EXPECT_TRUE(is_rigid(r.T_eye_cam));
  EXPECT_LT(r.max_px, 1e-6);
}

TEST(DecomposeProjection, SplitsKRtWithSkewAndAnyPositiveScale) {
  const Matrix34 P = 0.0037 * truth_P();
  const ProjectionDecomposition d = decompose_projection(P);
  EXPECT_TRUE(d.K.isApprox(truth_K(), 1e-10));
  EXPECT_TRUE(d.T.isApprox(kTruthPose, 1e-10));
  EXPECT_FALSE(d.mirrored);
  Matrix34 singular = P;
  singular.col(2) = singular.col(0);
  EXPECT_THROW(decompose_projection(singular), Error);
}

std::string message_of(const std::vector<SpaamCorrespondence>& c) {
  try {
    solve_spaam(c);
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(SpaamDegenerate, FivePointsAskForMoreAlignments) {
  EXPECT_THAT(message_of(simulate(5, 2.0, 1)),
              HasSubstr("needs at least 6 alignments, got 5: confirm more"));
}

TEST(SpaamDegenerate, OneDepthAsksToMoveNearerAndFarther) {
  std::vector<SpaamCorrespondence> c = simulate(12, 2.0, 1);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> xy(-60.0, 60.0), z(398.0, 402.0);
  for (SpaamCorrespondence& k : c) k.p_cam_mm = Eigen::Vector3d(xy(rng), xy(rng), z(rng));
  const std::string m = message_of(c);
  EXPECT_THAT(m, HasSubstr("lie at nearly one depth"));
  EXPECT_THAT(m, HasSubstr("move your head nearer to and farther from the marker"));
}

TEST(SpaamDegenerate, CollinearPointsAskToMoveInEveryDirection) {
  std::vector<SpaamCorrespondence> c = simulate(12, 2.0, 1);
  for (std::size_t i = 0; i < c.size(); ++i) {
    const double s = static_cast<double>(i) / (c.size() - 1.0);
    c[i].p_cam_mm = Eigen::Vector3d(20.0, 10.0, 300.0) + s * Eigen::Vector3d(30.0, -10.0, 200.0);
  }
  const std::string m = message_of(c);
  EXPECT_THAT(m, HasSubstr("lie on (nearly) one line"));
  EXPECT_THAT(m, HasSubstr("move your head sideways and up and down"));
}

TEST(SpaamDegenerate, CoplanarPointsAskToVaryTheHeadInAllDirections) {
  // A tilted plane through the working volume: the depths spread, but no thickness.
  std::vector<SpaamCorrespondence> c = simulate(12, 2.0, 1);
  std::mt19937 rng(6);
  std::uniform_real_distribution<double> a(-80.0, 80.0), b(-100.0, 100.0);
  for (SpaamCorrespondence& k : c) {
    const double s = a(rng), t = b(rng);
    k.p_cam_mm = Eigen::Vector3d(100.0 + s, t, 400.0 + 0.8 * t);
  }
  const std::string m = message_of(c);
  EXPECT_THAT(m, HasSubstr("lie in (nearly) one plane"));
  EXPECT_THAT(m, HasSubstr("vary your head position in all three directions"));
}

TEST(SpaamDegenerate, OneCrosshairPixelAndBadValuesAreRefused) {
  std::vector<SpaamCorrespondence> c = simulate(12, 0.0, 1);
  for (SpaamCorrespondence& k : c) k.display_px = Eigen::Vector2d(200.0, 100.0);
  EXPECT_THAT(message_of(c), HasSubstr("same crosshair pixel"));
  c = simulate(12, 0.0, 1);
  c[3].p_cam_mm.z() = -5.0;
  EXPECT_THAT(message_of(c), HasSubstr("alignment 4 has its point at z = -5.0 mm"));
  c = simulate(12, 0.0, 1);
  c[0].display_px.x() = std::nan("");
  EXPECT_THAT(message_of(c), HasSubstr("alignment 1 has a non-finite value"));
}

}  // namespace
}  // namespace ostd::model
