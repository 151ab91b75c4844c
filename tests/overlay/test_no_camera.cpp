// The "no camera" state: nothing of the case, the red indicator, and the reason as text
// beside it, which is drawn again only when it changes.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <memory>
#include <vector>

#include "overlay/display.hpp"
#include "overlay/renderer.hpp"
#include "tests/overlay/overlay_test_support.hpp"

namespace ostd::overlay {
namespace {

using Eigen::Vector3d;
using Eigen::Vector3f;

struct Counts {
  int red = 0;    // the indicator's pure red
  int text = 0;   // grey (equal channels), right of the indicator
  int other = 0;  // anything else lit
};

Counts count(const cv::Mat& rgba) {
  Counts c;
  const IndicatorRect origin = message_origin(rgba.rows);
  for (int y = 0; y < rgba.rows; ++y) {
    for (int x = 0; x < rgba.cols; ++x) {
      const cv::Vec4b& p = rgba.at<cv::Vec4b>(y, x);
      if (p[0] == 0 && p[1] == 0 && p[2] == 0) continue;
      if (p[0] == 255 && p[1] == 0 && p[2] == 0) {
        ++c.red;
      } else if (p[0] == p[1] && p[1] == p[2] && x >= origin.column && y >= origin.row) {
        ++c.text;
      } else {
        ++c.other;
      }
    }
  }
  return c;
}

class NoCamera : public ::testing::Test {
 protected:
  void SetUp() override {
    display_ = open_offscreen_display(test::kWidth, test::kHeight);
    // A case that would cover the whole picture if it were drawn.
    objects_ = {test::unlit("big", test::square(400.0), Vector3f(0, 1, 0), Vector3d::Zero())};
    renderer_ = std::make_unique<Renderer>(*display_, objects_);
  }
  cv::Mat draw(const std::string& message, double brightness = 1.0) {
    DrawParams p;
    p.P_display_marker =
        test::look_at(test::display_intrinsics(), {0, 0, 400}, {0, 0, 0}, Vector3d(0, 1, 0));
    p.state = TrackingState::kNoCamera;
    p.message = message;
    p.brightness = brightness;
    renderer_->draw(p);
    display_->present();
    return display_->read_pixels();
  }
  std::unique_ptr<Display> display_;
  std::vector<SceneObject> objects_;
  std::unique_ptr<Renderer> renderer_;
};

TEST_F(NoCamera, ShowsTheRedIndicatorAndTheReasonAndNothingOfTheCase) {
  const cv::Mat picture = draw("NO CAMERA: DEVICE GONE\nv4l2:/dev/video0 - attempt 2 of 10");
  test::write_png(picture, "state_no_camera.png");
  const Counts c = count(picture);
  const IndicatorRect r = indicator_rect(test::kHeight);
  EXPECT_EQ(c.red, r.size * r.size);
  EXPECT_GT(c.text, 200) << "two lines of text";
  EXPECT_EQ(c.other, 0) << "the green case must not be drawn";
  // Two lines: lit rows in two bands, one below the other.
  int first_row = -1, last_row = -1;
  for (int y = 0; y < picture.rows; ++y) {
    for (int x = message_origin(test::kHeight).column; x < picture.cols; ++x) {
      if (picture.at<cv::Vec4b>(y, x)[0] > 0) {
        if (first_row < 0) first_row = y;
        last_row = y;
        break;
      }
    }
  }
  EXPECT_GT(last_row - first_row, 2 * r.size) << "a second line below the first";
}

TEST_F(NoCamera, ANewMessageIsDrawnAndTheSameOneAgainIsIdentical) {
  const cv::Mat gone = draw("NO CAMERA: DEVICE GONE");
  const cv::Mat again = draw("NO CAMERA: DEVICE GONE");
  const cv::Mat frames = draw("NO CAMERA: NO FRAMES");
  EXPECT_EQ(cv::norm(gone, again, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(gone, frames, cv::NORM_L1), 0.0);
}

TEST_F(NoCamera, TheTextFollowsTheBrightness) {
  const cv::Mat full = draw("NO CAMERA: NO FRAMES", 1.0);
  const cv::Mat dim = draw("NO CAMERA: NO FRAMES", 0.5);
  double full_max = 0, dim_max = 0;
  const IndicatorRect origin = message_origin(test::kHeight);
  const cv::Rect text(origin.column, origin.row, test::kWidth - origin.column, 3 * origin.size);
  std::vector<cv::Mat> channels;
  cv::split(full(text), channels);
  cv::minMaxLoc(channels[0], nullptr, &full_max);
  cv::split(dim(text), channels);
  cv::minMaxLoc(channels[0], nullptr, &dim_max);
  EXPECT_GT(full_max, 240.0);
  EXPECT_NEAR(dim_max, full_max / 2, 1.0);
  EXPECT_EQ(count(draw("NO CAMERA: NO FRAMES", 0.0)).text, 0);
}

}  // namespace
}  // namespace ostd::overlay
