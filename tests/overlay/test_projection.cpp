// clip_from_projection: the one place the OpenCV pixel convention meets GL's clip space.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "daemon/common/error.hpp"
#include "overlay/renderer.hpp"
#include "tests/overlay/overlay_test_support.hpp"

namespace ostd::overlay {
namespace {

using test::kHeight;
using test::kWidth;

constexpr double kNear = 100.0;
constexpr double kFar = 1000.0;

test::Matrix34d example_projection() {
  return test::look_at(test::display_intrinsics(), {40, -90, 380}, {5, -10, 0}, {0, 1, 0});
}

Eigen::Vector3d ndc(const Eigen::Matrix4d& clip, const Eigen::Vector3d& X) {
  return (clip * X.homogeneous()).hnormalized();
}

// Where GL puts the centre of the pixel that read_pixels returns at (column u, row v):
// x_window = u + 0.5, y_window = height - v - 0.5, as NDC.
Eigen::Vector2d ndc_of_pixel_centre(const Eigen::Vector2d& uv) {
  return {(uv.x() + 0.5) / kWidth * 2 - 1, (kHeight - uv.y() - 0.5) / kHeight * 2 - 1};
}

TEST(ClipFromProjection, PutsEachPixelOfPOnThatGlPixelsCentre) {
  const test::Matrix34d P = example_projection();
  const Eigen::Matrix4d clip = clip_from_projection(P, kWidth, kHeight, kNear, kFar);
  for (const Eigen::Vector3d& X : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(25, 25, 0),
                                   Eigen::Vector3d(-60, -70, 20), Eigen::Vector3d(30, -40, 35)}) {
    SCOPED_TRACE(X.transpose());
    const Eigen::Vector2d expected = ndc_of_pixel_centre(test::project(P, X));
    const Eigen::Vector3d got = ndc(clip, X);
    EXPECT_NEAR(got.x(), expected.x(), 1e-12);
    EXPECT_NEAR(got.y(), expected.y(), 1e-12);
  }
}

TEST(ClipFromProjection, MapsTheTopLeftPixelCentreToTheTopLeftOfNdc) {
  // A point P sends to pixel (0, 0) and one it sends to (w-1, h-1).
  const test::Matrix34d P = example_projection();
  const Eigen::Matrix3d M = P.leftCols<3>();
  const Eigen::Matrix4d clip = clip_from_projection(P, kWidth, kHeight, kNear, kFar);
  const Eigen::Vector3d top_left = M.inverse() * (Eigen::Vector3d(0, 0, 1) * 400 - P.col(3));
  const Eigen::Vector3d bottom_right =
      M.inverse() * (Eigen::Vector3d(kWidth - 1, kHeight - 1, 1) * 400 - P.col(3));
  EXPECT_NEAR(ndc(clip, top_left).x(), -1 + 1.0 / kWidth, 1e-12);
  EXPECT_NEAR(ndc(clip, top_left).y(), 1 - 1.0 / kHeight, 1e-12);
  EXPECT_NEAR(ndc(clip, bottom_right).x(), 1 - 1.0 / kWidth, 1e-12);
  EXPECT_NEAR(ndc(clip, bottom_right).y(), -1 + 1.0 / kHeight, 1e-12);
}

TEST(ClipFromProjection, MapsNearAndFarDepthToTheEndsOfNdcDepth) {
  const test::Matrix34d P = example_projection();
  const Eigen::Matrix4d clip = clip_from_projection(P, kWidth, kHeight, kNear, kFar);
  // Points on the optical axis at a given depth: X = C + d · (viewing direction).
  const Eigen::Matrix3d M = P.leftCols<3>();
  const Eigen::Vector3d eye = -M.inverse() * P.col(3);
  const Eigen::Vector3d axis = M.row(2).transpose().normalized();
  EXPECT_NEAR(ndc(clip, eye + kNear * axis).z(), -1.0, 1e-9);
  EXPECT_NEAR(ndc(clip, eye + kFar * axis).z(), 1.0, 1e-9);
  EXPECT_LT(ndc(clip, eye + 300 * axis).z(), ndc(clip, eye + 301 * axis).z());
  // The clip w is the depth in millimetres.
  EXPECT_NEAR((clip * (eye + 400 * axis).homogeneous()).w(), 400.0, 1e-9);
  // Behind the eye: negative w, which GL clips away.
  EXPECT_LT((clip * (eye - 50 * axis).homogeneous()).w(), 0.0);
}

TEST(ClipFromProjection, IgnoresThePositiveScaleOfP) {
  const test::Matrix34d P = example_projection();
  const Eigen::Matrix4d a = clip_from_projection(P, kWidth, kHeight, kNear, kFar);
  const Eigen::Matrix4d b = clip_from_projection(7.25 * P, kWidth, kHeight, kNear, kFar);
  EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-12 * a.cwiseAbs().maxCoeff());
}

TEST(ClipFromProjection, RejectsAnUnusableProjectionOrRange) {
  const test::Matrix34d P = example_projection();
  EXPECT_THROW(clip_from_projection(test::Matrix34d::Zero(), kWidth, kHeight, kNear, kFar), Error);
  EXPECT_THROW(clip_from_projection(P, kWidth, kHeight, 0.0, kFar), Error);
  EXPECT_THROW(clip_from_projection(P, kWidth, kHeight, kFar, kNear), Error);
  EXPECT_THROW(clip_from_projection(P, 0, kHeight, kNear, kFar), Error);
}

}  // namespace
}  // namespace ostd::overlay
