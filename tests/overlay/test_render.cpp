// The renderer on the offscreen display: what it draws lands where P says, in the colours
// and order the overlay promises.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <memory>

#include "overlay/display.hpp"
#include "overlay/renderer.hpp"
#include "tests/overlay/overlay_test_support.hpp"

namespace ostd::overlay {
namespace {

using Eigen::Vector3d;
using Eigen::Vector3f;
using test::kHeight;
using test::kWidth;

class Render : public ::testing::Test {
 protected:
  void SetUp() override { display_ = open_offscreen_display(kWidth, kHeight); }

  // Draws `objects` once and reads the picture back.
  cv::Mat draw(const std::vector<SceneObject>& objects, const test::Matrix34d& P,
               TrackingState state = TrackingState::kTracking, double brightness = 1.0) {
    Renderer renderer(*display_, objects);
    renderer.draw({P, state, brightness});
    display_->present();
    return display_->read_pixels();
  }

  static cv::Vec3b pixel(const cv::Mat& picture, const Eigen::Vector2d& uv) {
    const auto& p = picture.at<cv::Vec4b>(static_cast<int>(std::lround(uv.y())),
                                          static_cast<int>(std::lround(uv.x())));
    return {p[0], p[1], p[2]};
  }

  std::unique_ptr<Display> display_;
};

// A pose that is not special: the marker 400 mm away, seen from up and to the right,
// rolled a little, so no axis of the marker lines up with the display's.
test::Matrix34d oblique_projection() {
  return test::look_at(test::display_intrinsics(), {70, -110, 380}, {5, -5, 0},
                       Vector3d(0.2, 1, 0).normalized());
}

TEST_F(Render, FiducialsLandWithinOnePixelOfTheirProjection) {
  const test::Matrix34d P = oblique_projection();
  struct Fiducial {
    Vector3d centre;  // marker mm
    cv::Vec3b rgb;
  };
  // Spread over the picture, off its centre in both directions, and off the marker plane.
  const Fiducial fiducials[] = {{{45, 30, 0}, {255, 0, 0}},      {{-55, 25, 0}, {0, 255, 0}},
                                {{-40, -45, 0}, {0, 0, 255}},    {{35, -40, 15}, {0, 255, 255}},
                                {{0, 0, 40}, {255, 0, 255}},     {{10, 55, -20}, {255, 255, 0}},
                                {{-25, 40, 10}, {255, 255, 255}}};
  std::vector<SceneObject> objects;
  for (const auto& f : fiducials) {
    objects.push_back(test::unlit("fiducial", test::square(3.0),
                                  Vector3f(f.rgb[0], f.rgb[1], f.rgb[2]) / 255.0f, f.centre));
  }
  const cv::Mat picture = draw(objects, P);
  test::write_png(picture, "fiducials.png");

  double worst = 0;
  for (const auto& f : fiducials) {
    const Eigen::Vector2d expected = test::project(P, f.centre);
    SCOPED_TRACE(::testing::Message() << "fiducial at " << f.centre.transpose() << ", projected to "
                                      << expected.transpose());
    ASSERT_GT(expected.x(), 10);
    ASSERT_LT(expected.x(), kWidth - 11);
    ASSERT_GT(expected.y(), 10);
    ASSERT_LT(expected.y(), kHeight - 11);
    const test::Blob blob = test::find_colour(picture, f.rgb);
    ASSERT_GT(blob.pixels, 10) << "its colour is not in the picture";
    const double error = (blob.centroid - expected).norm();
    worst = std::max(worst, error);
    EXPECT_LT(error, 1.0) << "drawn at " << blob.centroid.transpose();
    // Tighter than the budget: a half-pixel slip (pixel corners taken for centres) fails.
    EXPECT_LT(error, 0.35) << "drawn at " << blob.centroid.transpose();

    // Not vacuous: the fiducials sit far enough off the picture's centre lines that a
    // flipped v (GL's bottom-up rows) or a flipped u would put them elsewhere.
    const Eigen::Vector2d v_flipped(expected.x(), kHeight - 1 - expected.y());
    const Eigen::Vector2d u_flipped(kWidth - 1 - expected.x(), expected.y());
    EXPECT_GT((blob.centroid - v_flipped).norm(), 5.0);
    EXPECT_GT((blob.centroid - u_flipped).norm(), 5.0);
  }
  RecordProperty("worst_centroid_error_px", std::to_string(worst));
}

TEST_F(Render, LostTrackingDrawsNothing) {
  const test::Matrix34d P = oblique_projection();
  const std::vector<SceneObject> objects = {
      test::unlit("big", test::square(60.0), Vector3f(1, 1, 1), Vector3d::Zero())};
  Renderer renderer(*display_, objects);
  renderer.draw({P, TrackingState::kTracking, 1.0});
  ASSERT_GT(test::lit_pixels(display_->read_pixels()), 1000) << "the square was not drawn";
  // The next frame, with tracking lost, must clear what the last one drew.
  renderer.draw({P, TrackingState::kLost, 1.0});
  EXPECT_EQ(test::lit_pixels(display_->read_pixels()), 0);
}

TEST_F(Render, BrightnessMultipliesAnUnlitColour) {
  const test::Matrix34d P = oblique_projection();
  const std::vector<SceneObject> objects = {
      test::unlit("patch", test::square(10.0), Vector3f(1.0f, 0.6f, 0.2f), Vector3d::Zero())};
  const Eigen::Vector2d centre = test::project(P, Vector3d::Zero());
  const cv::Vec3b full = pixel(draw(objects, P, TrackingState::kTracking, 1.0), centre);
  const cv::Vec3b half = pixel(draw(objects, P, TrackingState::kTracking, 0.5), centre);
  EXPECT_EQ(full, cv::Vec3b(255, 153, 51));  // the exact flat colour
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(half[c], full[c] / 2.0, 1.0) << "channel " << c;
}

TEST_F(Render, NearerOpaqueObjectHidesFartherOneInEitherOrder) {
  const test::Matrix34d P = oblique_projection();
  // Red 20 mm nearer the eye (marker z points toward it) than green, overlapping it.
  const SceneObject red = test::unlit("near", test::square(12.0), Vector3f(1, 0, 0), {0, 0, 20});
  const SceneObject green = test::unlit("far", test::square(12.0), Vector3f(0, 1, 0), {0, 0, 0});
  const Eigen::Vector2d shared = test::project(P, {0, 0, 20});
  for (const auto& objects : {std::vector{red, green}, std::vector{green, red}}) {
    SCOPED_TRACE(objects.front().name + " listed first");
    const cv::Mat picture = draw(objects, P);
    EXPECT_EQ(pixel(picture, shared), cv::Vec3b(255, 0, 0));
    EXPECT_GT(test::find_colour(picture, {0, 255, 0}).pixels, 20) << "green is not peeking out";
  }
}

TEST_F(Render, TranslucentObjectBlendsOverOpaqueOnesWhateverTheListOrder) {
  const test::Matrix34d P = oblique_projection();
  // Listed first, so only the renderer's opaque-first ordering gets the blend right.
  const SceneObject veil =
      test::unlit("veil", test::square(25.0), Vector3f(1, 1, 1), {0, 0, 10}, 0.5f);
  const SceneObject red = test::unlit("red", test::square(8.0), Vector3f(1, 0, 0), {0, 0, 0});
  const cv::Mat picture = draw({veil, red}, P);
  const cv::Vec3b over_red = pixel(picture, test::project(P, {0, 0, 0}));
  const cv::Vec3b over_black = pixel(picture, test::project(P, {0, 20, 10}));
  EXPECT_NEAR(over_red[0], 255, 1);
  EXPECT_NEAR(over_red[1], 128, 1.5);
  EXPECT_NEAR(over_red[2], 128, 1.5);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(over_black[c], 128, 1.5);
}

TEST_F(Render, HeadlightShadesByTheAngleToTheEye) {
  const test::Matrix34d P = oblique_projection();
  const Vector3d eye(70, -110, 380);
  // Two lit white squares: one turned to face the eye, one turned 60° away from that.
  auto facing = [&](const Vector3d& centre, double extra_deg) {
    SceneObject object = test::unlit("lit", test::square(6.0), Vector3f(1, 1, 1), centre);
    object.lit = true;
    const Vector3d to_eye = (eye - centre).normalized();
    Eigen::Matrix3d R = Eigen::Quaterniond::FromTwoVectors(Vector3d::UnitZ(), to_eye).matrix();
    const Vector3d side = to_eye.cross(Vector3d::UnitZ()).normalized();
    R = Eigen::AngleAxisd(extra_deg * EIGEN_PI / 180, side).matrix() * R;
    object.T_marker_object.topLeftCorner<3, 3>() = R;
    return object;
  };
  const Vector3d a(-30, 0, 0), b(30, 0, 0);
  const cv::Mat picture = draw({facing(a, 0), facing(b, 60)}, P);
  const cv::Vec3b straight = pixel(picture, test::project(P, a));
  const cv::Vec3b oblique = pixel(picture, test::project(P, b));
  // Lambert with 30 % ambient: 1 facing the eye, 0.3 + 0.7 cos 60° = 0.65 at 60°.
  EXPECT_NEAR(straight[0], 255, 2);
  EXPECT_NEAR(oblique[0], 0.65 * 255, 4);
  EXPECT_EQ(straight[0], straight[2]) << "white stays white";
}

}  // namespace
}  // namespace ostd::overlay
