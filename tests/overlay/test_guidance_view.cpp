// The guidance view on the offscreen display (Mesa's llvmpipe): the bullseye's dot and ring
// move with the entry and angle offsets as the trainee sees them, the alarm's frame and
// "NERVE" are there exactly when the alarm is, the nerve figure has its band's colour,
// and the drill's axis lands on the pixels P projects it to.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <numbers>
#include <vector>

#include "daemon/config/case_parser.hpp"
#include "daemon/guidance/guidance.hpp"
#include "daemon/sessions/replay.hpp"
#include "overlay/display.hpp"
#include "overlay/renderer.hpp"
#include "tests/overlay/overlay_test_support.hpp"

namespace ostd::overlay {
namespace {

namespace fs = std::filesystem;
using Eigen::Vector2d;
using Eigen::Vector3d;
using test::kHeight;
using test::kWidth;

cv::Vec3b rgb8(const std::array<float, 3>& rgb, float intensity = 1.0f) {
  auto c = [&](float v) { return static_cast<uchar>(std::lround(v * intensity * 255.0f)); };
  return {c(rgb[0]), c(rgb[1]), c(rgb[2])};
}

// The plan of the example case: straight down the case's z at (17, -45), entry at 20.5.
const Vector3d kEntry(17.011, -45.171, 20.5);

class GuidanceViewDraw : public ::testing::Test {
 protected:
  void SetUp() override { display_ = open_offscreen_display(kWidth, kHeight); }

  // The trainee's eye 380 mm above the entry looking down, the case's +y up on the display:
  // the display's right is the case's +x and its down the case's −y.
  static test::Matrix34d from_above() {
    return test::look_at(test::display_intrinsics(), kEntry + Vector3d(0, 0, 380), kEntry,
                         Vector3d::UnitY());
  }

  static GuidanceView on_plan() {
    GuidanceView v;
    v.tip_mm = kEntry - Vector3d(0, 0, 3);
    v.direction = -Vector3d::UnitZ();
    v.plan_axis = -Vector3d::UnitZ();
    v.planned_depth_mm = 10;
    v.depth_mm = 3;
    v.depth_remaining_mm = 7;
    v.nerve_distance_mm = 9;
    v.band = GuidanceBand::kGreen;
    return v;
  }

  cv::Mat draw(const GuidanceView& view, const test::Matrix34d& P,
               TrackingState state = TrackingState::kTracking, double brightness = 1.0) {
    Renderer renderer(*display_, {});
    DrawParams params;
    params.P_display_marker = P;
    params.state = state;
    params.brightness = brightness;
    params.show_state_indicator = false;
    params.guidance = view;
    renderer.draw(params);
    display_->present();
    return display_->read_pixels();
  }

  // The bullseye's square (and a margin), where the dot and the ring are found.
  static cv::Mat target_area(const cv::Mat& picture) {
    const TargetLayout l = target_layout(kWidth, kHeight);
    const int r = l.radius_px + 8;
    return picture(cv::Rect(l.centre.x() - r, l.centre.y() - r, 2 * r + 1, 2 * r + 1)).clone();
  }
  static Vector2d in_picture(const test::Blob& blob) {
    const TargetLayout l = target_layout(kWidth, kHeight);
    const int r = l.radius_px + 8;
    return blob.centroid + Vector2d(l.centre.x() - r, l.centre.y() - r);
  }

  std::unique_ptr<Display> display_;
};

TEST_F(GuidanceViewDraw, TheLayoutFitsTheMicrodisplayBesideTheIndicator) {
  const TargetLayout l = target_layout(kWidth, kHeight);
  const IndicatorRect indicator = indicator_rect(kHeight);
  EXPECT_GT(l.centre.y() - l.radius_px, indicator.row + indicator.size + 5)
      << "below the indicator";
  EXPECT_GE(l.centre.x() - l.radius_px, l.frame_px + 4) << "inside the alarm's frame";
  EXPECT_GT(l.bar_column, l.centre.x() + l.radius_px + 4) << "the bar beside the bullseye";
  EXPECT_LT(l.figures_row + 4 * l.figures_pitch, kHeight - l.frame_px) << "the figures fit";
  EXPECT_EQ(l.radius_px, 44);
}

TEST_F(GuidanceViewDraw, TheDotMovesWithTheEntryOffsetAsTheTraineeSeesIt) {
  const test::Matrix34d P = from_above();
  const auto [right, down] = target_axes(P, -Vector3d::UnitZ());
  EXPECT_NEAR((right - Vector3d::UnitX()).norm(), 0, 1e-9);
  EXPECT_NEAR((down + Vector3d::UnitY()).norm(), 0, 1e-9);

  const TargetLayout l = target_layout(kWidth, kHeight);
  const Vector2d centre = l.centre.cast<double>();
  const double px_per_mm = l.radius_px / kTargetFullScaleMm;
  struct Case {
    Vector3d offset_mm;
    Vector2d expected_px;
  };
  const Case cases[] = {
      {{0, 0, 0}, centre},
      {{1, 0, 0}, centre + Vector2d(px_per_mm, 0)},           // right of the axis: right
      {{0, 0.5, 0}, centre + Vector2d(0, -0.5 * px_per_mm)},  // the case's +y is up
      {{-0.6, -0.8, 0}, centre + Vector2d(-0.6, 0.8) * px_per_mm},
      {{5, 0, 0}, centre + Vector2d(l.radius_px, 0)},  // beyond full scale: on the ring
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(::testing::Message() << "offset " << c.offset_mm.transpose());
    GuidanceView v = on_plan();
    v.lateral_offset_mm = c.offset_mm;
    EXPECT_NEAR((target_dot_px(v, P, l) - c.expected_px).norm(), 0, 1e-9);
    const cv::Mat picture = draw(v, P);
    const test::Blob dot = test::find_colour(target_area(picture), rgb8(kDrillRgb), 1);
    ASSERT_GT(dot.pixels, 20);
    EXPECT_NEAR((in_picture(dot) - c.expected_px).norm(), 0, 0.5);
  }
}

TEST_F(GuidanceViewDraw, TheRingShowsWhereTheDrillLeansScaledByItsAngle) {
  const test::Matrix34d P = from_above();
  const TargetLayout l = target_layout(kWidth, kHeight);
  const double px_per_deg = l.radius_px / kTargetFullScaleDeg;
  GuidanceView v = on_plan();
  v.lateral_offset_mm = {0, -1, 0};  // the dot down, out of the ring's way
  const double tilt = 5 * std::numbers::pi / 180;
  v.direction = {std::sin(tilt), 0, -std::cos(tilt)};
  v.tilt = {std::sin(tilt), 0, 0};
  v.angle_deg = 5;
  const Vector2d expected = l.centre.cast<double>() + Vector2d(5 * px_per_deg, 0);
  EXPECT_NEAR((target_ring_px(v, P, l) - expected).norm(), 0, 1e-9);
  const test::Blob ring = test::find_colour(target_area(draw(v, P)), rgb8(kTiltRgb), 1);
  ASSERT_GT(ring.pixels, 20);
  EXPECT_NEAR((in_picture(ring) - expected).norm(), 0, 0.5);
  // On the plan's axis the ring is at the centre.
  v.tilt.setZero();
  v.angle_deg = 0;
  const test::Blob centred = test::find_colour(target_area(draw(v, P)), rgb8(kTiltRgb), 1);
  EXPECT_NEAR((in_picture(centred) - l.centre.cast<double>()).norm(), 0, 0.5);
}

TEST_F(GuidanceViewDraw, TheAlarmFrameAndNerveAreThereExactlyWhenTheAlarmIs) {
  const test::Matrix34d P = from_above();
  const TargetLayout l = target_layout(kWidth, kHeight);
  const cv::Vec3b red = rgb8(kBandRedRgb);
  auto frame_is_red = [&](const cv::Mat& picture) {
    int red_pixels = 0, edge_pixels = 0;
    for (int v = 0; v < kHeight; ++v) {
      for (int u = 0; u < kWidth; ++u) {
        const bool edge = u < l.frame_px || v < l.frame_px || u >= kWidth - l.frame_px ||
                          v >= kHeight - l.frame_px;
        if (!edge) continue;
        ++edge_pixels;
        const auto& p = picture.at<cv::Vec4b>(v, u);
        red_pixels += p[0] == red[0] && p[1] == red[1] && p[2] == red[2];
      }
    }
    return std::pair{red_pixels, edge_pixels};
  };
  // The NERVE label: red pixels in the top band between the frame and the bullseye.
  auto label_pixels = [&](const cv::Mat& picture) {
    const cv::Mat top = picture(cv::Rect(kWidth / 4, l.frame_px, kWidth / 2, 40)).clone();
    return test::find_colour(top, red, 1).pixels;
  };
  GuidanceView v = on_plan();
  v.nerve_distance_mm = 1.9;
  v.band = GuidanceBand::kRed;
  const cv::Mat quiet = draw(v, P);
  EXPECT_EQ(frame_is_red(quiet).first, 0) << "red band, but no alarm: no frame";
  EXPECT_EQ(label_pixels(quiet), 0);

  v.alarm = true;
  const cv::Mat alarm = draw(v, P);
  test::write_png(alarm, "guidance_alarm.png");
  const auto [red_pixels, edge_pixels] = frame_is_red(alarm);
  EXPECT_EQ(red_pixels, edge_pixels) << "the whole frame is red";
  EXPECT_GT(label_pixels(alarm), 80) << "NERVE in large red letters";
  // The alarm holds with the tool lost and with the case lost: it is drawn anyway.
  v.tool_seen = false;
  EXPECT_EQ(frame_is_red(draw(v, P, TrackingState::kLost)).first, edge_pixels);
  // Brightness scales it like everything else; 0 is off.
  v.tool_seen = true;
  const cv::Mat dim = draw(v, P, TrackingState::kTracking, 0.5);
  const auto& corner = dim.at<cv::Vec4b>(0, 0);
  EXPECT_NEAR(corner[0], 128, 1);
  EXPECT_EQ(test::lit_pixels(draw(v, P, TrackingState::kTracking, 0.0)), 0);
}

TEST_F(GuidanceViewDraw, TheNerveFigureHasItsBandsColour) {
  const test::Matrix34d P = from_above();
  const TargetLayout l = target_layout(kWidth, kHeight);
  const cv::Rect nerve_line(l.figures_column, l.figures_row + 3 * l.figures_pitch, 110,
                            l.figures_pitch);
  const cv::Rect depth_line(l.figures_column, l.figures_row + 2 * l.figures_pitch, 110,
                            l.figures_pitch);
  const GuidanceBand bands[] = {GuidanceBand::kGreen, GuidanceBand::kAmber, GuidanceBand::kRed};
  for (const GuidanceBand band : bands) {
    SCOPED_TRACE(static_cast<int>(band));
    GuidanceView v = on_plan();
    v.band = band;
    const cv::Mat picture = draw(v, P);
    if (band == GuidanceBand::kGreen) test::write_png(picture, "guidance_view.png");
    const cv::Mat line = picture(nerve_line).clone();
    EXPECT_GT(test::find_colour(line, rgb8(band_rgb(band)), 1).pixels, 30);
    for (const GuidanceBand other : bands) {
      if (other != band) {
        EXPECT_EQ(test::find_colour(line, rgb8(band_rgb(other)), 1).pixels, 0);
      }
    }
    EXPECT_EQ(test::find_colour(line, rgb8(kFigureRgb), 1).pixels, 0) << "not white";
    EXPECT_GT(test::find_colour(picture(depth_line).clone(), rgb8(kFigureRgb), 1).pixels, 30)
        << "the other figures are white";
  }
}

TEST_F(GuidanceViewDraw, TheDrillAxisLandsOnItsProjectedPixels) {
  // An oblique eye, the drill 5 mm right of the plan and leaning, so that nothing of the
  // axis lines up with the display's rows or columns.
  const test::Matrix34d P =
      test::look_at(test::display_intrinsics(), {90, -120, 360}, kEntry + Vector3d(20, 0, 0),
                    Vector3d(0.2, 1, 0).normalized());
  GuidanceView v = on_plan();
  v.tip_mm = kEntry + Vector3d(25, 3, -2);
  v.direction = Vector3d(0.3, -0.2, -1).normalized();
  v.depth_remaining_mm = 0;  // no line ahead of the tip
  const cv::Mat picture = draw(v, P);
  test::write_png(picture, "guidance_axis.png");
  const cv::Vec3b cyan = rgb8(kDrillRgb);
  const auto is_cyan = [&](const Vector2d& uv) {
    const auto& p = picture.at<cv::Vec4b>(static_cast<int>(std::lround(uv.y())),
                                          static_cast<int>(std::lround(uv.x())));
    return std::abs(p[0] - cyan[0]) <= 1 && std::abs(p[1] - cyan[1]) <= 1 &&
           std::abs(p[2] - cyan[2]) <= 1;
  };
  const Vector2d tip = test::project(P, v.tip_mm);
  const Vector2d back = test::project(P, v.tip_mm - kDrillAxisBackMm * v.direction);
  ASSERT_GT(std::min(tip.x(), back.x()), 140) << "right of the target view";
  ASSERT_GT((back - tip).norm(), 15);
  const Vector2d normal = Vector2d(tip.y() - back.y(), back.x() - tip.x()).normalized();
  for (double k = 1; k < kDrillAxisBackMm; k += 2) {
    const Vector2d uv = test::project(P, v.tip_mm - k * v.direction);
    SCOPED_TRACE(::testing::Message() << k << " mm behind the tip, at " << uv.transpose());
    EXPECT_TRUE(is_cyan(uv));
    EXPECT_FALSE(is_cyan(uv + 4 * normal)) << "2 px wide, not more";
    EXPECT_FALSE(is_cyan(uv - 4 * normal));
  }
  EXPECT_FALSE(is_cyan(tip + 6 * (tip - back).normalized())) << "nothing past the tip";

  // Without the tool, or without the case's pose: no axis.
  v.tool_seen = false;
  EXPECT_EQ(test::find_colour(draw(v, P), cyan, 1).pixels, 0) << "no axis, no dot, no bar";
  v.tool_seen = true;
  const cv::Mat lost = draw(v, P, TrackingState::kLost);
  const cv::Mat right_half = lost(cv::Rect(140, 0, kWidth - 140, kHeight)).clone();
  EXPECT_EQ(test::find_colour(right_half, cyan, 1).pixels, 0);
}

TEST_F(GuidanceViewDraw, TheDepthBarFillsToTheDepthAndGoesRedPastTheApex) {
  const test::Matrix34d P = from_above();
  const TargetLayout l = target_layout(kWidth, kHeight);
  const cv::Rect bar(l.bar_column, l.bar_row, l.bar_width,
                     l.bar_length + static_cast<int>(kBarOvershootMm * l.bar_length / 10) + 2);
  GuidanceView v = on_plan();
  v.depth_mm = 2.5;
  v.depth_remaining_mm = 7.5;
  const cv::Mat quarter = draw(v, P)(bar).clone();
  EXPECT_EQ(test::find_colour(quarter, rgb8(kDrillRgb), 1).pixels, l.bar_width * 22)
      << "a quarter of 88 rows";
  EXPECT_EQ(test::find_colour(quarter, rgb8(kBandRedRgb), 1).pixels, 0);
  v.depth_mm = 11;
  v.depth_remaining_mm = -1;
  const cv::Mat past = draw(v, P)(bar).clone();
  EXPECT_EQ(test::find_colour(past, rgb8(kDrillRgb), 1).pixels, l.bar_width * l.bar_length);
  EXPECT_EQ(test::find_colour(past, rgb8(kBandRedRgb), 1).pixels, l.bar_width * 9)
      << "1 mm past the apex: 8.8 rows";
}

}  // namespace
}  // namespace ostd::overlay

namespace ostd::overlay {
namespace {

// The picture of the README: the example case seen as test_example_case sees it, the
// drill 1 mm off the planned entry and leaning 5°, 8.3 mm deep, its figures computed by
// daemon/guidance from the case's plan and canal, as the frame loop will.
TEST(GuidanceExample, TheExampleCaseWithADrillOffItsPlan) {
  const fs::path case_file = test::example_case_dir() / "case.toml";
  const config::Parsed<config::Case> parsed = config::parse_case_file(case_file);
  ASSERT_TRUE(parsed.value && parsed.value->plan);
  const config::CasePlan& plan = *parsed.value->plan;
  const auto objects = test::load_case(case_file);
  const SceneObject* canal = nullptr;
  for (const auto& o : objects)
    if (o.name == plan.nerve_object) canal = &o;
  ASSERT_NE(canal, nullptr);
  const guidance::NerveSurface nerve(canal->mesh.positions, canal->mesh.indices,
                                     canal->T_marker_object);
  const Vector3d entry(plan.entry_mm[0], plan.entry_mm[1], plan.entry_mm[2]);
  const double tilt = 5 * std::numbers::pi / 180;
  const Vector3d direction(std::sin(tilt), 0, -std::cos(tilt));
  const guidance::DrillPose drill{entry + Vector3d(1, 0, 0) + 8.3 / std::cos(tilt) * direction,
                                  direction};
  const guidance::Figures f = guidance::compute_figures(plan, nerve, drill);
  std::printf(
      "guidance figures: offset %.2f mm, angle %.2f deg, depth remaining %.2f mm, "
      "nerve %.2f mm (%s)\n",
      f.entry_offset_mm, f.angle_deg, f.depth_remaining_mm, f.nerve_distance_mm,
      guidance::to_string(f.band));
  EXPECT_NEAR(f.angle_deg, 5, 1e-9);
  EXPECT_NEAR(f.depth_remaining_mm, 10 - 8.3, 1e-9);
  EXPECT_EQ(f.band, guidance::Band::kAmber) << f.nerve_distance_mm;

  // The view as the frame loop makes it: from the frame's record of the tip, its axis and
  // the figures (sessions::recorded_guidance_view), and so as a replay makes it again.
  sessions::FrameSample sample;
  sample.tip_case_mm = drill.tip_mm;
  sample.axis_case = drill.direction;
  sample.guidance = sessions::GuidanceSample{f.entry_offset_mm, f.angle_deg, f.depth_remaining_mm,
                                             f.nerve_distance_mm, f.within_margin};
  const GuidanceView view = sessions::recorded_guidance_view(sample, *sample.guidance, plan);
  EXPECT_TRUE(view.tool_seen);
  EXPECT_NEAR((view.lateral_offset_mm - f.lateral_offset_mm).norm(), 0, 1e-12);
  EXPECT_NEAR((view.tilt - f.tilt).norm(), 0, 1e-12);
  EXPECT_NEAR((view.plan_axis + Vector3d::UnitZ()).norm(), 0, 1e-12);
  EXPECT_NEAR(view.planned_depth_mm, 10, 1e-12);
  EXPECT_EQ(view.angle_deg, f.angle_deg);
  EXPECT_EQ(view.depth_mm, f.depth_mm);
  EXPECT_EQ(view.depth_remaining_mm, f.depth_remaining_mm);
  EXPECT_EQ(view.nerve_distance_mm, f.nerve_distance_mm);
  EXPECT_EQ(view.band, static_cast<GuidanceBand>(f.band));
  EXPECT_EQ(view.alarm, f.within_margin);

  const Vector3d jaw_centre(0, -50, 12);
  const test::Matrix34d P = test::look_at(
      test::display_intrinsics(), jaw_centre + Vector3d(65, -95, 125), jaw_centre, {0, 1, 0});
  const auto display = open_offscreen_display(test::kWidth, test::kHeight);
  Renderer renderer(*display, objects);
  DrawParams params{P, TrackingState::kTracking, 1.0};
  params.guidance = view;
  renderer.draw(params);
  display->present();
  const cv::Mat picture = display->read_pixels();
  std::printf("guidance picture: %s\n", test::write_png(picture, "guidance_example.png").c_str());
  EXPECT_GT(test::find_colour(picture, rgb8(kBandAmberRgb), 1).pixels, 30) << "NRV in amber";
  EXPECT_TRUE([&] {
    const Vector2d uv = test::project(P, drill.tip_mm - 10 * direction);
    const auto& p = picture.at<cv::Vec4b>(static_cast<int>(std::lround(uv.y())),
                                          static_cast<int>(std::lround(uv.x())));
    return p[0] <= 1 && std::abs(p[1] - 230) <= 1 && p[2] == 255;
  }()) << "the axis over the jaw";
}

}  // namespace
}  // namespace ostd::overlay
