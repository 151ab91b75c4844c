// Eq. 6–8: the eye←camera transform from one marker seen by both, and the scale factor.
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "daemon/common/error.hpp"
#include "daemon/model/eye_calibration.hpp"
#include "daemon/model/transform.hpp"

namespace ostd::model {
namespace {

// Entries of a product of two rigid transforms with unit rotations and translations of a
// few hundred mm: rounding is ~1e-13, so 1e-9 is tight enough that any wrong form (which
// is off by whole millimetres or whole rotation angles here) fails by far.
constexpr double kTol = 1e-9;

Eigen::Matrix3d rotation(double angle, const Eigen::Vector3d& axis) {
  return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
}

// A constructed rig: the eye is turned and shifted relative to the camera by a known
// T_eye_cam, and the marker sits in front of both. Rotations chosen so that R_eye_marker
// and R_cam_marker do not commute, which is what separates the paper's forms of Eq. 7.
struct Rig {
  Eigen::Matrix4d T_eye_cam_truth =
      make_rigid(rotation(0.35, {0.2, 1.0, -0.4}), Eigen::Vector3d(-121.241, 2.0144, -20.8211));
  Eigen::Matrix4d T_cam_marker =
      make_rigid(rotation(0.6, {1.0, -0.3, 0.2}), Eigen::Vector3d(30.0, -45.0, 400.0));
  Eigen::Matrix4d T_eye_marker = T_eye_cam_truth * T_cam_marker;  // what the eye sees
};

TEST(Eq6And7EyeFromCamera, RecoversAKnownTEyeCamFromOneMarkerSeenByBoth) {
  const Rig rig;
  const Eigen::Matrix4d got = compute_T_eye_cam(rig.T_eye_marker, rig.T_cam_marker);
  EXPECT_TRUE(got.isApprox(rig.T_eye_cam_truth, kTol)) << got << "\nexpected\n"
                                                       << rig.T_eye_cam_truth;
  EXPECT_TRUE(is_rigid(got));
  // Eq. 6 in words: for every marker point, eye coordinates = T_eye_cam · camera coordinates.
  for (const Eigen::Vector3d& p_m :
       std::vector<Eigen::Vector3d>{{0, 0, 0}, {25, 25, 0}, {-25, 10, 5}}) {
    const Eigen::Vector3d p_c = transform_point(rig.T_cam_marker, p_m);
    const Eigen::Vector3d p_e = transform_point(rig.T_eye_marker, p_m);
    EXPECT_NEAR((transform_point(got, p_c) - p_e).norm(), 0.0, kTol);
  }
}

TEST(Eq6And7EyeFromCamera, RotationAndTranslationMatchTheDerivedComponentForm) {
  const Rig rig;
  const Eigen::Matrix3d R_em = rig.T_eye_marker.topLeftCorner<3, 3>();
  const Eigen::Matrix3d R_cm = rig.T_cam_marker.topLeftCorner<3, 3>();
  const Eigen::Vector3d t_em = rig.T_eye_marker.topRightCorner<3, 1>();
  const Eigen::Vector3d t_cm = rig.T_cam_marker.topRightCorner<3, 1>();
  // R_e←c = R_e←m R_c←m⁻¹ (Eq. 6's elimination of P_m), t_e←c = t_e←m − R_e←c t_c←m.
  const Eigen::Matrix3d R = R_em * R_cm.inverse();
  const Eigen::Vector3d t = t_em - R * t_cm;
  const Eigen::Matrix4d got = compute_T_eye_cam(rig.T_eye_marker, rig.T_cam_marker);
  EXPECT_TRUE((got.topLeftCorner<3, 3>().isApprox(R, kTol)));
  EXPECT_NEAR((got.topRightCorner<3, 1>() - t).norm(), 0.0, kTol);
}

// The mistakes the convention guards against each give a different, wrong transform on
// the same data: if compute_T_eye_cam made any of them, the recovery test above fails,
// and these show that the failure would be large, not a rounding matter.
TEST(Eq6And7EyeFromCamera, InvertedConventionAndPaperTransposeFormGiveTheInverseNotTheAnswer) {
  const Rig rig;
  const Eigen::Matrix4d right = compute_T_eye_cam(rig.T_eye_marker, rig.T_cam_marker);

  // Mistake 1: composing the other way round, T_cam_marker · T_eye_marker⁻¹ (= T_cam_eye).
  const Eigen::Matrix4d inverted = rig.T_cam_marker * invert_rigid(rig.T_eye_marker);
  EXPECT_GT((inverted - rig.T_eye_cam_truth).cwiseAbs().maxCoeff(), 1.0);
  EXPECT_TRUE(inverted.isApprox(invert_rigid(rig.T_eye_cam_truth), kTol));

  // Mistake 2: the paper's Eq. 7 taken literally as eye←camera. It solves for the
  // transpose, R_e←cᵀ = R_e←m R_c←m⁻¹, so its R_e←c is the transpose of ours, and its
  // t_e←c = t_c←m − R_e←c t_e←m.
  const Eigen::Matrix3d R_em = rig.T_eye_marker.topLeftCorner<3, 3>();
  const Eigen::Matrix3d R_cm = rig.T_cam_marker.topLeftCorner<3, 3>();
  const Eigen::Vector3d t_em = rig.T_eye_marker.topRightCorner<3, 1>();
  const Eigen::Vector3d t_cm = rig.T_cam_marker.topRightCorner<3, 1>();
  const Eigen::Matrix3d R_paper = (R_em * R_cm.inverse()).transpose();
  const Eigen::Vector3d t_paper = t_cm - R_paper * t_em;
  const Eigen::Matrix4d paper = make_rigid(R_paper, t_paper);
  EXPECT_GT((paper - right).cwiseAbs().maxCoeff(), 1.0);
  // ...and what it really is: the camera←eye transform, the inverse of ours, which is
  // exactly the reading of Eq. 6's third line, P_e = R_e←cᵀ (P_c − t_e←c).
  EXPECT_TRUE(paper.isApprox(invert_rigid(right), kTol));
  const Eigen::Vector3d p_m(25, -25, 0);
  const Eigen::Vector3d p_c = transform_point(rig.T_cam_marker, p_m);
  const Eigen::Vector3d p_e = transform_point(rig.T_eye_marker, p_m);
  EXPECT_NEAR((R_paper.transpose() * (p_c - t_paper) - p_e).norm(), 0.0, kTol);

  // Mistake 3: the middle translation form Eq. 7 prints, t_c←m − R_e←m⁻¹ R_c←m t_e←m,
  // has the rotations in the wrong order; with non-commuting rotations it is off.
  const Eigen::Vector3d t_middle = t_cm - R_em.inverse() * R_cm * t_em;
  EXPECT_GT((t_middle - t_paper).norm(), 1.0);

  // Mistake 4: transposing the rotation but keeping our translation.
  const Eigen::Matrix4d half =
      make_rigid(right.topLeftCorner<3, 3>().transpose(), right.topRightCorner<3, 1>());
  EXPECT_GT((half - rig.T_eye_cam_truth).cwiseAbs().maxCoeff(), 0.1);
}

TEST(Eq6And7EyeFromCamera, TableOneLikeRigWithIdentityRotationGivesThePureOffset) {
  // The paper's rig: camera and eye on one bar, R ≈ I; then T_eye_cam is the offset alone
  // whatever the marker's pose.
  const Eigen::Vector3d offset(-121.241, 2.0144, -20.8211);
  const Eigen::Matrix4d T_eye_cam = make_rigid(Eigen::Matrix3d::Identity(), offset);
  const Eigen::Matrix4d T_cam_marker =
      make_rigid(rotation(0.25, {0, 0, 1}), Eigen::Vector3d(0, -100, 400));
  const Eigen::Matrix4d got = compute_T_eye_cam(T_eye_cam * T_cam_marker, T_cam_marker);
  EXPECT_TRUE((got.topLeftCorner<3, 3>().isIdentity(kTol)));
  EXPECT_NEAR((got.topRightCorner<3, 1>() - offset).norm(), 0.0, kTol);
}

TEST(Eq6And7EyeFromCamera, RejectsANonRigidPose) {
  Eigen::Matrix4d scaled = Eigen::Matrix4d::Identity();
  scaled.topLeftCorner<3, 3>() *= 2.0;
  EXPECT_THROW(compute_T_eye_cam(scaled, Eigen::Matrix4d::Identity()), Error);
  EXPECT_THROW(compute_T_eye_cam(Eigen::Matrix4d::Identity(), scaled), Error);
}

TEST(Eq8ScaleFactor, WidthsOfAProjectedMarkerEdgeGiveTheDepthRatio) {
  // The same 50 mm marker edge imaged fronto-parallel at depth Z1 on the virtual-eye
  // screen and at depth Z2 on the OSTD screen; pinhole width = fx · 50 / Z, so
  // W_eu / W_ou = Z2 / Z1 (Eq. 8). The skew does not change a horizontal edge's width.
  const Intrinsics K{520.7812, 520.6107, 330.9274, 237.5057, -0.1944};
  const Eigen::Vector3d a(-25, 25, 0), b(25, 25, 0);
  const double Z1 = 400.0, Z2 = 1885.712;
  const double w_eu = projected_edge_width(
      K, make_rigid(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, Z1)), a, b);
  const double w_ou = projected_edge_width(
      K, make_rigid(Eigen::Matrix3d::Identity(), Eigen::Vector3d(10, -5, Z2)), a, b);
  // Widths of tens of pixels from a few operations: 1e-9 px covers rounding.
  EXPECT_NEAR(w_eu, 520.7812 * 50.0 / Z1, 1e-9);
  EXPECT_NEAR(w_ou, 520.7812 * 50.0 / Z2, 1e-9);
  const double scale = scale_factor(w_eu, w_ou);
  EXPECT_NEAR(scale, Z2 / Z1, 1e-12);  // ratio of order 5: relative rounding ~1e-15
  EXPECT_NEAR(scale, 4.71428, 1e-9);   // Table 1's value, for this constructed Z2
}

TEST(Eq8ScaleFactor, RejectsWidthsThatAreNotPositive) {
  EXPECT_THROW(scale_factor(10.0, 0.0), Error);
  EXPECT_THROW(scale_factor(0.0, 10.0), Error);
  EXPECT_THROW(scale_factor(-3.0, 10.0), Error);
  EXPECT_THROW(scale_factor(std::nan(""), 10.0), Error);
  EXPECT_THROW(projected_edge_width(Intrinsics{500, 500, 320, 240, 0}, Eigen::Matrix4d::Identity(),
                                    Eigen::Vector3d(0, 0, -1), Eigen::Vector3d(1, 0, 5)),
               Error);
}

}  // namespace
}  // namespace ostd::model
