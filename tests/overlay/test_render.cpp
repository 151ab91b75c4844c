// The renderer on the offscreen display: what it draws lands where P says, in the colours
// and order the overlay promises.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <memory>
#include <vector>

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
    return draw(objects, {P, state, brightness});
  }
  cv::Mat draw(const std::vector<SceneObject>& objects, const DrawParams& params) {
    Renderer renderer(*display_, objects);
    renderer.draw(params);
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

TEST_F(Render, LostTrackingDrawsNothingOfTheCase) {
  const test::Matrix34d P = oblique_projection();
  const std::vector<SceneObject> objects = {
      test::unlit("big", test::square(60.0), Vector3f(1, 1, 1), Vector3d::Zero())};
  Renderer renderer(*display_, objects);
  renderer.draw({P, TrackingState::kTracking, 1.0});
  ASSERT_GT(test::lit_pixels(display_->read_pixels()), 1000) << "the square was not drawn";
  // The next frame, with tracking lost, must clear what the last one drew.
  renderer.draw({P, TrackingState::kLost, 1.0, false});
  EXPECT_EQ(test::lit_pixels(display_->read_pixels()), 0);
}

// The state indicator's square on the test display, and the picture in and around it.
IndicatorRect indicator() {
  return indicator_rect(kHeight);
}

bool in_indicator(int row, int col) {
  const IndicatorRect r = indicator();
  return row >= r.row && row < r.row + r.size && col >= r.column && col < r.column + r.size;
}

// Every pixel of the indicator's square, as a list of RGB values.
std::vector<cv::Vec3b> indicator_pixels(const cv::Mat& picture) {
  std::vector<cv::Vec3b> out;
  for (int row = 0; row < picture.rows; ++row) {
    for (int col = 0; col < picture.cols; ++col) {
      if (!in_indicator(row, col)) continue;
      const auto& p = picture.at<cv::Vec4b>(row, col);
      out.emplace_back(p[0], p[1], p[2]);
    }
  }
  return out;
}

// Lit pixels outside the indicator's square.
int lit_pixels_outside_indicator(const cv::Mat& picture) {
  int count = 0;
  for (int row = 0; row < picture.rows; ++row) {
    for (int col = 0; col < picture.cols; ++col) {
      const auto& p = picture.at<cv::Vec4b>(row, col);
      if (!in_indicator(row, col) && (p[0] != 0 || p[1] != 0 || p[2] != 0)) ++count;
    }
  }
  return count;
}

// Sum of one channel over the picture outside the indicator's square.
double channel_sum_outside_indicator(const cv::Mat& picture, int channel) {
  double sum = 0;
  for (int row = 0; row < picture.rows; ++row) {
    for (int col = 0; col < picture.cols; ++col) {
      if (!in_indicator(row, col)) sum += picture.at<cv::Vec4b>(row, col)[channel];
    }
  }
  return sum;
}

TEST(IndicatorRect, IsFourPercentOfTheHeightInTheTopLeftCornerAndNeverTiny) {
  const IndicatorRect r = indicator_rect(240);
  EXPECT_EQ(r.size, 10);  // 4 % of 240 is 9.6
  EXPECT_EQ(r.column, 10);
  EXPECT_EQ(r.row, 10);
  EXPECT_EQ(indicator_rect(1080).size, 43);
  EXPECT_EQ(indicator_rect(100).size, 6);  // 4 px would be lost in the optics
  EXPECT_EQ(indicator_rect(100).column, 6);
}

TEST_F(Render, LostTrackingShowsARedSquareInTheCornerAndNothingElse) {
  const test::Matrix34d P = oblique_projection();
  // A case big enough to cover the corner, so a stray drawing of it would show.
  const std::vector<SceneObject> objects = {
      test::unlit("big", test::square(200.0), Vector3f(1, 1, 1), Vector3d::Zero())};
  const cv::Mat picture = draw(objects, P, TrackingState::kLost);
  test::write_png(picture, "state_lost.png");
  for (const cv::Vec3b& p : indicator_pixels(picture)) {
    EXPECT_GE(p[0], 250);
    EXPECT_EQ(p[1], 0);
    EXPECT_EQ(p[2], 0);
  }
  EXPECT_EQ(lit_pixels_outside_indicator(picture), 0);
  // Exactly the square: its pixel count and centre, not one pixel off in either direction.
  const IndicatorRect r = indicator();
  const test::Blob red = test::find_colour(picture, {255, 0, 0});
  EXPECT_EQ(red.pixels, r.size * r.size);
  EXPECT_NEAR(red.centroid.x(), r.column + (r.size - 1) / 2.0, 1e-9);
  EXPECT_NEAR(red.centroid.y(), r.row + (r.size - 1) / 2.0, 1e-9);
}

TEST_F(Render, LostTrackingShowsTheIndicatorWithoutAnyObjects) {
  const cv::Mat picture = draw({}, test::Matrix34d::Zero(), TrackingState::kLost);
  EXPECT_EQ(test::find_colour(picture, {255, 0, 0}).pixels, indicator().size * indicator().size);
  EXPECT_EQ(lit_pixels_outside_indicator(picture), 0);
}

TEST_F(Render, LowConfidenceDimsTheCaseAndShowsAnAmberSquare) {
  const test::Matrix34d P = oblique_projection();
  // Opaque, lit and translucent parts, like a case: the dimming must scale all of them.
  SceneObject lit = test::unlit("lit", test::square(10.0), Vector3f(0.2f, 0.9f, 0.6f), {30, 0, 5});
  lit.lit = true;
  const std::vector<SceneObject> objects = {
      test::unlit("veil", test::square(25.0), Vector3f(1, 1, 1), {0, 0, 10}, 0.5f),
      test::unlit("patch", test::square(10.0), Vector3f(1.0f, 0.6f, 0.2f), Vector3d::Zero()), lit};
  const cv::Mat tracking = draw(objects, P, TrackingState::kTracking);
  const cv::Mat low = draw(objects, P, TrackingState::kLowConfidence);
  test::write_png(low, "state_low_confidence.png");

  for (const cv::Vec3b& p : indicator_pixels(low)) {
    // Amber: red full, green three quarters, no blue.
    EXPECT_GE(p[0], 250);
    EXPECT_NEAR(p[1], 0.75 * 255, 2);
    EXPECT_EQ(p[2], 0);
  }
  for (const cv::Vec3b& p : indicator_pixels(tracking)) EXPECT_EQ(p, cv::Vec3b(0, 0, 0));

  // The same pixels lit, each at kLowConfidenceIntensity of its tracking colour.
  const cv::Vec3b full = pixel(tracking, test::project(P, Vector3d::Zero()));
  const cv::Vec3b dim = pixel(low, test::project(P, Vector3d::Zero()));
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(dim[c], kLowConfidenceIntensity * full[c], 1.0) << "channel " << c;
  }
  EXPECT_EQ(lit_pixels_outside_indicator(low), test::lit_pixels(tracking));
  for (int c = 0; c < 3; ++c) {
    const double ratio =
        channel_sum_outside_indicator(low, c) / channel_sum_outside_indicator(tracking, c);
    EXPECT_NEAR(ratio, kLowConfidenceIntensity, 0.01) << "channel " << c;
  }
}

TEST_F(Render, IndicatorStaysVisibleOverACaseThatCoversTheCorner) {
  const test::Matrix34d P = oblique_projection();
  const std::vector<SceneObject> objects = {
      test::unlit("big", test::square(200.0), Vector3f(0, 0, 1), Vector3d::Zero())};
  const cv::Mat tracking = draw(objects, P, TrackingState::kTracking);
  for (const cv::Vec3b& p : indicator_pixels(tracking)) {
    ASSERT_EQ(p, cv::Vec3b(0, 0, 255)) << "the case does not cover the corner";
  }
  const cv::Mat low = draw(objects, P, TrackingState::kLowConfidence);
  for (const cv::Vec3b& p : indicator_pixels(low)) EXPECT_EQ(p, cv::Vec3b(255, 191, 0));
  EXPECT_EQ(test::find_colour(low, {0, 0, 128}, 1).pixels,
            kWidth * kHeight - indicator().size * indicator().size);
}

TEST_F(Render, TrackingLeavesTheCornerBlack) {
  const test::Matrix34d P = oblique_projection();
  const std::vector<SceneObject> objects = {
      test::unlit("patch", test::square(10.0), Vector3f(1, 1, 1), Vector3d::Zero())};
  const cv::Mat picture = draw(objects, P, TrackingState::kTracking);
  ASSERT_GT(test::lit_pixels(picture), 100) << "the patch was not drawn";
  for (const cv::Vec3b& p : indicator_pixels(picture)) EXPECT_EQ(p, cv::Vec3b(0, 0, 0));
}

TEST_F(Render, IndicatorCanBeTurnedOff) {
  const test::Matrix34d P = oblique_projection();
  const std::vector<SceneObject> objects = {
      test::unlit("patch", test::square(10.0), Vector3f(1, 1, 1), Vector3d::Zero())};
  EXPECT_EQ(test::lit_pixels(draw(objects, {P, TrackingState::kLost, 1.0, false})), 0);
  const cv::Mat low = draw(objects, {P, TrackingState::kLowConfidence, 1.0, false});
  EXPECT_GT(test::lit_pixels(low), 100) << "the dimmed case is still drawn";
  for (const cv::Vec3b& p : indicator_pixels(low)) EXPECT_EQ(p, cv::Vec3b(0, 0, 0));
}

TEST_F(Render, BrightnessScalesTheIndicatorAndZeroDrawsNothingInAnyState) {
  const test::Matrix34d P = oblique_projection();
  const std::vector<SceneObject> objects = {
      test::unlit("patch", test::square(10.0), Vector3f(1, 1, 1), Vector3d::Zero())};
  for (const TrackingState state :
       {TrackingState::kTracking, TrackingState::kLowConfidence, TrackingState::kLost}) {
    SCOPED_TRACE(static_cast<int>(state));
    EXPECT_EQ(test::lit_pixels(draw(objects, P, state, 0.0)), 0);
  }
  const cv::Mat half = draw(objects, P, TrackingState::kLost, 0.5);
  for (const cv::Vec3b& p : indicator_pixels(half)) {
    EXPECT_NEAR(p[0], 128, 1);
    EXPECT_EQ(p[1], 0);
  }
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
