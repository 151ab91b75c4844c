// V4l2Source against the kernel's vivid driver, in the guest: negotiation and its
// messages, mmap streaming with monotonic timestamps, draining to the newest frame,
// bytesperline, field orders, the multi-planar API with a data offset, and a marker
// written into vivid's output, read back from its capture and tracked to its pose — by
// V4l2Source and the tracker here, and by the ostd binary.
#include <linux/videodev2.h>
#include <sys/ioctl.h>

#include <algorithm>
#include <chrono>
#include <sstream>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "daemon/calibration/calibration_file.hpp"
#include "daemon/capture/v4l2_source.hpp"
#include "daemon/common/clock.hpp"
#include "daemon/tracking/marker_tracker.hpp"
#include "tests/e2e/ostd_process.hpp"
#include "tests/vm/guest_support.hpp"

namespace ostd::vm {
namespace {

using capture::CameraError;
using capture::CameraFault;
using capture::V4l2Field;
using capture::V4l2Options;
using capture::V4l2Source;

config::CameraConfig camera(int width = 640, int height = 480, const std::string& format = "YUYV") {
  config::CameraConfig cam;
  cam.width = width;
  cam.height = height;
  cam.pixel_format = format;
  cam.fps = 30;
  return cam;
}

void select_input(const std::string& capture, const std::string& prefix) {
  const V4l2Node node(capture);
  for (uint32_t i = 0; i < 16; ++i) {
    v4l2_input in{};
    in.index = i;
    if (ioctl(node.fd(), VIDIOC_ENUMINPUT, &in) < 0) break;
    if (std::string(reinterpret_cast<char*>(in.name)).starts_with(prefix)) {
      ASSERT_EQ(ioctl(node.fd(), VIDIOC_S_INPUT, &i), 0) << capture;
      return;
    }
  }
  FAIL() << capture << " has no input " << prefix;
}

std::string error_of(const std::function<void()>& f, CameraFault* fault = nullptr) {
  try {
    f();
  } catch (const CameraError& e) {
    if (fault != nullptr) *fault = e.fault();
    return e.what();
  }
  return "no error";
}

class VividV4l2 : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto n = vivid_or_none(0);
    if (!n) GTEST_SKIP() << "no vivid instance 0 (run in the guest: make vm-test)";
    nodes_ = *n;
    select_input(nodes_.capture, "Webcam");
  }
  VividNodes nodes_;
};

TEST_F(VividV4l2, AFormatTheDeviceDoesNotOfferIsRefusedListingWhatItOffers) {
  CameraFault fault{};
  const std::string e =
      error_of([&] { V4l2Source(nodes_.capture, camera(640, 480, "MJPEG")); }, &fault);
  EXPECT_EQ(fault, CameraFault::kWrongFormat);
  EXPECT_NE(e.find("v4l2:" + nodes_.capture +
                   ": \"vivid\" does not offer pixel_format MJPEG; "
                   "it offers YUYV, UYVY, YVYU"),
            std::string::npos)
      << e;
  EXPECT_NE(e.find("GREY"), std::string::npos) << e;
  EXPECT_NE(e.find("more that ostd does not read"), std::string::npos) << e;
}

TEST_F(VividV4l2, ASizeTheDeviceDoesNotOfferIsRefusedListingItsSizes) {
  CameraFault fault{};
  const std::string e = error_of([&] { V4l2Source(nodes_.capture, camera(641, 480)); }, &fault);
  EXPECT_EQ(fault, CameraFault::kWrongFormat);
  // The webcam input's discrete sizes, as VIDIOC_ENUM_FRAMESIZES gives them.
  EXPECT_NE(e.find("does not offer 641x480 in YUYV"), std::string::npos) << e;
  EXPECT_NE(e.find("it offers 320x180, 640x360, 640x480, 1280x720"), std::string::npos) << e;
}

TEST_F(VividV4l2, StreamsMmapBuffersWithMonotonicTimestampsInOrder) {
  V4l2Source source(nodes_.capture, camera());
  EXPECT_TRUE(source.monotonic_timestamps());
  EXPECT_FALSE(source.multiplanar());
  EXPECT_EQ(source.fourcc(), V4L2_PIX_FMT_YUYV);
  EXPECT_EQ(source.field(), static_cast<uint32_t>(V4L2_FIELD_NONE));
  EXPECT_NE(source.describe().find("640x480 YUYV"), std::string::npos) << source.describe();
  int64_t last = 0;
  for (uint64_t i = 0; i < 8; ++i) {
    const std::optional<capture::Frame> f = source.next();
    ASSERT_TRUE(f);
    EXPECT_EQ(f->sequence, i);
    EXPECT_EQ(f->gray.cols, 640);
    EXPECT_EQ(f->gray.rows, 480);
    // The driver's timestamps are on the daemon's clock: before now, and increasing.
    EXPECT_LE(f->t_capture_us, monotonic_us());
    EXPECT_GT(f->t_capture_us, last);
    last = f->t_capture_us;
  }
}

TEST_F(VividV4l2, DrainsToTheNewestFrameAndCountsTheRestAsDropped) {
  V4l2Source source(nodes_.capture, camera());
  ASSERT_TRUE(source.next());
  const uint64_t dropped_before = source.dropped();
  const int64_t before_pause = monotonic_us();
  // Long enough for the driver to fill every buffer the source has queued.
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const std::optional<capture::Frame> f = source.next();
  ASSERT_TRUE(f);
  EXPECT_GT(source.dropped(), dropped_before) << "older buffers were dequeued and skipped";
  EXPECT_GT(f->t_capture_us, before_pause) << "the frame handed out was filled during the pause";
}

// The test pattern of alternating lines: a field put on the wrong rows inverts it.
class VividFields : public VividV4l2 {
 protected:
  void SetUp() override {
    VividV4l2::SetUp();
    if (IsSkipped()) return;
    select_input(nodes_.capture, "S-Video");
    const V4l2Node cap(nodes_.capture);
    cap.set_control("Test Pattern", cap.menu_index("Test Pattern", "Alternating Hor Lines"));
    cap.set_control("OSD Text Mode", cap.menu_index("OSD Text Mode", "None"));
  }
  void TearDown() override {
    if (IsSkipped()) return;
    const V4l2Node cap(nodes_.capture);
    cap.set_control("Test Pattern", 0);
    select_input(nodes_.capture, "Webcam");
  }
  cv::Mat grab(V4l2Field field, uint32_t* got = nullptr) {
    V4l2Options options;
    options.field = field;
    V4l2Source source(nodes_.capture, camera(720, 480), options);
    if (got != nullptr) *got = source.field();
    source.next();  // the first buffer may precede the pattern's settings
    return source.next()->gray;
  }
};

// Rows that are the same in two interlaced frames: the pattern's, without whatever of
// vivid's own changes from frame to frame.
std::vector<int> steady_rows(const cv::Mat& a, const cv::Mat& b) {
  std::vector<int> rows;
  for (int r = 0; r < a.rows; ++r) {
    if (cv::norm(a.row(r), b.row(r), cv::NORM_INF) == 0.0) rows.push_back(r);
  }
  return rows;
}

TEST_F(VividFields, SequentialFieldsAreWovenIntoTheInterlacedFrame) {
  uint32_t field = 0;
  const cv::Mat interlaced = grab(V4l2Field::kInterlaced, &field);
  ASSERT_EQ(field, static_cast<uint32_t>(V4L2_FIELD_INTERLACED));
  const std::vector<int> rows = steady_rows(interlaced, grab(V4l2Field::kInterlaced));
  ASSERT_GT(rows.size(), 470u);
  ASSERT_GT(cv::norm(interlaced.row(rows[10]), interlaced.row(rows[10] + 1), cv::NORM_L1), 0.0)
      << "the pattern changes from row to row, so a misplaced field shows";
  for (const V4l2Field order : {V4l2Field::kSeqTopBottom, V4l2Field::kSeqBottomTop}) {
    const cv::Mat woven = grab(order, &field);
    ASSERT_EQ(field, static_cast<uint32_t>(order == V4l2Field::kSeqTopBottom ? V4L2_FIELD_SEQ_TB
                                                                             : V4L2_FIELD_SEQ_BT));
    int wrong = 0;
    for (const int r : rows) wrong += cv::norm(woven.row(r), interlaced.row(r), cv::NORM_INF) > 0;
    EXPECT_EQ(wrong, 0) << "rows that differ from the interlaced frame, field order " << field;
  }
}

TEST_F(VividFields, AFieldPerBufferLandsOnItsOwnRowsAndTheRowsBetweenAreInterpolated) {
  // Noise: a field's own lines are never the mean of the rows around them.
  const V4l2Node cap(nodes_.capture);
  cap.set_control("Test Pattern", cap.menu_index("Test Pattern", "Noise"));
  V4l2Options options;
  options.field = V4l2Field::kAlternate;
  V4l2Source source(nodes_.capture, camera(720, 480), options);
  ASSERT_EQ(source.field(), static_cast<uint32_t>(V4L2_FIELD_ALTERNATE));
  source.next();
  // A row is interpolated when it is the mean of the rows above and below it.
  auto interpolated_parity = [](const cv::Mat& m) {
    int even = 0, odd = 0;
    for (int r = 1; r + 1 < m.rows; ++r) {
      cv::Mat mean;
      cv::addWeighted(m.row(r - 1), 0.5, m.row(r + 1), 0.5, 0.0, mean);
      if (cv::norm(mean, m.row(r), cv::NORM_INF) <= 1.0) ++(r % 2 == 0 ? even : odd);
    }
    return std::pair(even, odd);
  };
  std::vector<int> own_parity;
  for (int i = 0; i < 12; ++i) {
    // Uneven pauses, so that the newest field is not always of the same parity.
    std::this_thread::sleep_for(std::chrono::milliseconds(7 * (i % 5)));
    const cv::Mat f = source.next()->gray;
    ASSERT_EQ(f.rows, 480);
    const auto [even, odd] = interpolated_parity(f);
    // One parity is all interpolated (239 rows between the first and last), the other
    // is the field's own lines of noise, none of them a mean.
    EXPECT_TRUE((even >= 238 && odd == 0) || (odd >= 238 && even == 0))
        << "interpolated even rows " << even << ", odd rows " << odd;
    own_parity.push_back(even > odd ? 1 : 0);
  }
  // The frame handed out is the newest field, so consecutive frames need not alternate;
  // but both fields must turn up, on their own rows.
  EXPECT_NE(std::count(own_parity.begin(), own_parity.end(), 0), 0) << "never a top field";
  EXPECT_NE(std::count(own_parity.begin(), own_parity.end(), 1), 0) << "never a bottom field";
}

class VividLoop : public ::testing::Test {
 protected:
  void start(int instance) {
    const auto n = vivid_or_none(instance);
    if (!n) GTEST_SKIP() << "no vivid instance " << instance;
    nodes_ = *n;
    loop_hdmi(nodes_, instance, 640, 480);
    writer_ = std::make_unique<LoopWriter>(nodes_, 640, 480);
    truth_ = marker_pose();
    writer_->show(marker_picture(truth_));
    ASSERT_TRUE(wait_until([&] { return writer_->written() > 4; }, 20)) << writer_->error();
  }
  void TearDown() override {
    writer_.reset();
    if (!nodes_.capture.empty()) select_input(nodes_.capture, "Webcam");
  }
  // Frames from the capture until one equals what is written (the loop shows the test
  // pattern until the output streams); then the marker's pose from the tracker.
  void expect_tracked_to_truth(V4l2Source& source) {
    const cv::Mat want = marker_picture(truth_);
    std::optional<capture::Frame> f;
    ASSERT_TRUE(wait_until(
        [&] {
          f = source.next();
          return f && cv::norm(f->gray, want, cv::NORM_INF) == 0.0;
        },
        30))
        << "the looped picture never arrived unchanged";
    const model::Calibration cal =
        calibration::load_calibration(test::source_config_dir() / "calibration/paper-device.yaml");
    tracking::MarkerTracker tracker(config::TrackingConfig{}, cal.camera, cal.distortion);
    const tracking::TrackResult r = tracker.track(f->gray, f->t_capture_us);
    ASSERT_TRUE(r.detected);
    const Eigen::Vector3d dt = r.T_cam_marker.block<3, 1>(0, 3) - truth_.block<3, 1>(0, 3);
    EXPECT_LT(dt.head<2>().norm(), 0.2) << dt.transpose();
    EXPECT_LT(std::abs(dt.z()), 1.0) << dt.transpose();
    EXPECT_LT(rotation_error_deg(r.T_cam_marker, truth_), 0.5);
  }
  VividNodes nodes_;
  std::unique_ptr<LoopWriter> writer_;
  Eigen::Matrix4d truth_;
};

TEST_F(VividLoop, AMarkerWrittenToTheOutputIsReadBackAndTrackedToItsPose) {
  start(0);
  if (IsSkipped()) return;
  V4l2Source source(nodes_.capture, camera());
  expect_tracked_to_truth(source);
}

TEST_F(VividLoop, APaddedBytesPerLineGivesTheSamePicture) {
  start(0);
  if (IsSkipped()) return;
  V4l2Options padded;
  padded.bytes_per_line = 640 * 2 + 128;
  V4l2Source source(nodes_.capture, camera(), padded);
  EXPECT_EQ(source.bytes_per_line(), 640 * 2 + 128);
  expect_tracked_to_truth(source);
}

TEST_F(VividLoop, AMultiPlanarDeviceWithADataOffsetGivesTheSamePicture) {
  start(1);
  if (IsSkipped()) return;
  ASSERT_TRUE(nodes_.multiplanar) << "vivid instance 1 is loaded with multiplanar=2";
  V4l2Source source(nodes_.capture, camera());
  EXPECT_TRUE(source.multiplanar());
  expect_tracked_to_truth(source);
}

TEST_F(VividLoop, OstdTracksTheLoopedMarkerToItsPose) {
  start(0);
  if (IsSkipped()) return;
  const std::filesystem::path dir = test::make_temp_dir("vm-track");
  const std::filesystem::path config = write_v4l2_config(dir, nodes_.capture);
  const test::ProcessResult r =
      test::run_ostd({"track", "--config", config.string(), "--input", "v4l2:" + nodes_.capture,
                      "--frames", "40", "--json"},
                     300);
  ASSERT_EQ(r.status, 0) << r.err;
  // The first frames may still be the test pattern; the last ones are the marker.
  std::istringstream lines(r.out);
  std::string line, last_detected;
  int detected = 0;
  while (std::getline(lines, line)) {
    const nlohmann::json j = nlohmann::json::parse(line);
    if (j["detected"].get<bool>()) {
      ++detected;
      last_detected = line;
    }
  }
  ASSERT_GT(detected, 0) << r.out << r.err;
  const nlohmann::json j = nlohmann::json::parse(last_detected);
  Eigen::Matrix4d T;
  for (int i = 0; i < 16; ++i) T(i / 4, i % 4) = j["T_cam_marker"][i].get<double>();
  EXPECT_LT((T.block<3, 1>(0, 3) - truth_.block<3, 1>(0, 3)).norm(), 1.0) << last_detected;
  EXPECT_LT(rotation_error_deg(T, truth_), 0.5) << last_detected;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace ostd::vm
