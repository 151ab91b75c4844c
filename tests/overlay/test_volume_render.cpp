// The scan in the overlay: a ball of bone in air, ray-cast on the offscreen display,
// lands where the projection puts it, stops at an opaque surface in front of it, and is cut
// by the clipping plane.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "daemon/common/error.hpp"
#include "overlay/display.hpp"
#include "overlay/renderer.hpp"
#include "tests/overlay/overlay_test_support.hpp"

namespace ostd::overlay {
namespace {

using test::kHeight;
using test::kWidth;

constexpr double kBallRadius = 12.0;
const Eigen::Vector3d kBallCentre(0, 0, 0);

// 64³ voxels of 0.5 mm around the case origin: cortical bone (1500 HU) in a ball, air
// (−1000 HU) around it, a smooth step of one voxel between them.
VolumeImage ball() {
  VolumeImage v;
  v.nx = v.ny = v.nz = 64;
  const double h = 0.5;
  v.T_marker_voxel.setIdentity();
  v.T_marker_voxel.diagonal().head<3>().setConstant(h);
  v.T_marker_voxel.topRightCorner<3, 1>().setConstant(-h * 31.5);
  v.values.resize(64 * 64 * 64);
  for (int k = 0; k < 64; ++k) {
    for (int j = 0; j < 64; ++j) {
      for (int i = 0; i < 64; ++i) {
        const Eigen::Vector3d p = (v.T_marker_voxel * Eigen::Vector4d(i, j, k, 1)).head<3>();
        const double inside =
            std::clamp((kBallRadius - (p - kBallCentre).norm()) / h + 0.5, 0.0, 1.0);
        v.values[static_cast<std::size_t>((k * 64 + j) * 64 + i)] =
            static_cast<float>(-1000.0 + 2500.0 * inside);
      }
    }
  }
  return v;
}

test::Matrix34d view() {
  return test::look_at(test::display_intrinsics(), Eigen::Vector3d(0, 0, 200),
                       Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitY());
}

DrawParams tracking(const test::Matrix34d& P) {
  DrawParams p;
  p.P_display_marker = P;
  p.state = TrackingState::kTracking;
  p.show_state_indicator = false;
  return p;
}

// Lit pixels and how far the furthest one is from the ball's projected centre.
struct Footprint {
  int lit = 0;
  double max_radius_px = 0;
};
Footprint footprint(const cv::Mat& rgba, const test::Matrix34d& P) {
  const Eigen::Vector2d c = test::project(P, kBallCentre);
  Footprint f;
  for (int r = 0; r < rgba.rows; ++r) {
    for (int col = 0; col < rgba.cols; ++col) {
      const cv::Vec4b px = rgba.at<cv::Vec4b>(r, col);
      if (px[0] + px[1] + px[2] < 30) continue;
      ++f.lit;
      f.max_radius_px = std::max(f.max_radius_px, (Eigen::Vector2d(col, r) - c).norm());
    }
  }
  return f;
}

TEST(VolumeRender, TheBallLandsWhereItsProjectionIs) {
  std::unique_ptr<Display> display = open_offscreen_display(kWidth, kHeight);
  SceneVolume volume{ball(), VolumeRenderOptions{}};
  Renderer renderer(*display, {}, volume);
  const test::Matrix34d P = view();
  renderer.draw(tracking(P));
  const cv::Mat picture = display->read_pixels();
  test::write_png(picture, "volume_ball.png");
  // The silhouette of a 12 mm ball 200 mm away: f·r/√(d² − r²) pixels.
  const double f = test::display_intrinsics()(0, 0);
  const double radius_px = f * kBallRadius / std::sqrt(200.0 * 200.0 - kBallRadius * kBallRadius);
  const Footprint fp = footprint(picture, P);
  EXPECT_GT(fp.lit, 0.8 * M_PI * radius_px * radius_px);
  EXPECT_LT(fp.lit, 1.1 * M_PI * radius_px * radius_px);
  EXPECT_LT(fp.max_radius_px, radius_px + 1.5);
  const Eigen::Vector2d c = test::project(P, kBallCentre);
  const cv::Vec4b centre = picture.at<cv::Vec4b>(static_cast<int>(std::lround(c.y())),
                                                 static_cast<int>(std::lround(c.x())));
  EXPECT_GT(centre[0], 150) << "the bone's ivory at the ball's centre";
}

// An opaque square in front of the ball's left half hides it there; behind the ball it
// hides nothing of it.
TEST(VolumeRender, RaysStopAtAnOpaqueSurfaceInFront) {
  std::unique_ptr<Display> display = open_offscreen_display(kWidth, kHeight);
  const test::Matrix34d P = view();
  const Eigen::Vector2d c = test::project(P, kBallCentre);
  for (const double z : {30.0, -30.0}) {
    SceneObject plate = test::unlit("plate", test::square(15), Eigen::Vector3f(0, 0, 1),
                                    Eigen::Vector3d(-15, 0, z));
    Renderer renderer(*display, {plate}, SceneVolume{ball(), VolumeRenderOptions{}});
    renderer.draw(tracking(P));
    const cv::Mat picture = display->read_pixels();
    const int row = static_cast<int>(std::lround(c.y()));
    const cv::Vec4b left = picture.at<cv::Vec4b>(row, static_cast<int>(std::lround(c.x())) - 10);
    const cv::Vec4b right = picture.at<cv::Vec4b>(row, static_cast<int>(std::lround(c.x())) + 10);
    if (z > 0) {
      EXPECT_EQ(left[0], 0) << "in front: the plate's pure blue, no bone through it";
      EXPECT_EQ(left[2], 255);
    } else {
      EXPECT_GT(left[0], 100) << "behind: the ball over the plate";
    }
    EXPECT_GT(right[0], 100) << "the right half is not behind the plate";
  }
}

TEST(VolumeRender, TheClippingPlaneCutsTheBall) {
  std::unique_ptr<Display> display = open_offscreen_display(kWidth, kHeight);
  VolumeRenderOptions options;
  options.clip_plane = Eigen::Vector4d(-1, 0, 0, 0);  // cuts x < 0 away
  Renderer renderer(*display, {}, SceneVolume{ball(), options});
  const test::Matrix34d P = view();
  renderer.draw(tracking(P));
  const cv::Mat picture = display->read_pixels();
  const Eigen::Vector2d c = test::project(P, kBallCentre);
  const int row = static_cast<int>(std::lround(c.y()));
  EXPECT_EQ(picture.at<cv::Vec4b>(row, static_cast<int>(std::lround(c.x())) - 8)[0], 0);
  EXPECT_GT(picture.at<cv::Vec4b>(row, static_cast<int>(std::lround(c.x())) + 8)[0], 100);
}

TEST(VolumeRender, LostTrackingDrawsNoVolume) {
  std::unique_ptr<Display> display = open_offscreen_display(kWidth, kHeight);
  Renderer renderer(*display, {}, SceneVolume{ball(), VolumeRenderOptions{}});
  DrawParams lost = tracking(view());
  lost.state = TrackingState::kLost;
  renderer.draw(lost);
  EXPECT_EQ(test::lit_pixels(display->read_pixels()), 0);
}

TEST(VolumeRender, BadVolumesAndTransferFunctionsAreRefused) {
  std::unique_ptr<Display> display = open_offscreen_display(kWidth, kHeight);
  try {
    transfer_preset("marble");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bone, soft-tissue and canal"), std::string::npos);
  }
  VolumeImage empty;
  EXPECT_THROW(Renderer(*display, {}, SceneVolume{empty, VolumeRenderOptions{}}), Error);
  VolumeImage bad = ball();
  bad.values[100] = std::nanf("");
  EXPECT_THROW(Renderer(*display, {}, SceneVolume{bad, VolumeRenderOptions{}}), Error);
}

}  // namespace
}  // namespace ostd::overlay
