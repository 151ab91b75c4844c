// ReconnectingSource's logic at its seam (the opener), with scripted cameras: what the
// frames say while the camera is down, the bounded attempts, the journal lines. The real
// thing — a vivid camera disconnected, starved and unbound under the daemon — is
// tests/vm/test_vm_recovery.cpp, run by `make vm-test`.
#include <deque>
#include <functional>
#include <memory>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "daemon/capture/reconnecting_source.hpp"

namespace ostd::capture {
namespace {

// Delivers `frames` frames, then fails with `fault`.
class ScriptedCamera final : public FrameSource {
 public:
  ScriptedCamera(int frames, CameraFault fault) : frames_(frames), fault_(fault) {}
  std::optional<Frame> next() override {
    if (frames_-- <= 0) throw CameraError(fault_, "v4l2:/dev/video0: scripted failure");
    Frame f;
    f.gray = cv::Mat(4, 4, CV_8UC1, cv::Scalar(7));
    return f;
  }
  uint64_t dropped() const override { return 2; }
  std::string describe() const override { return "scripted camera"; }
  bool is_live() const override { return true; }

 private:
  int frames_;
  CameraFault fault_;
};

// Each open takes the next step: a camera with that many frames, or a failure to open.
struct Step {
  bool opens = true;
  int frames = 0;
  CameraFault fault = CameraFault::kDeviceGone;
};

class Reconnect : public ::testing::Test {
 protected:
  std::unique_ptr<ReconnectingSource> make(std::deque<Step> steps, int attempts = 3) {
    steps_ = std::move(steps);
    ReconnectOptions o;
    o.attempts = attempts;
    o.first_interval_s = 1e-4;  // the logic, not the waiting, is under test
    o.max_interval_s = 1e-3;
    o.down_frame_s = 1e-4;
    return std::make_unique<ReconnectingSource>(
        "v4l2:/dev/video0",
        [this]() -> std::unique_ptr<FrameSource> {
          ++opens_;
          if (steps_.empty()) throw CameraError(CameraFault::kDeviceGone, "no more steps");
          const Step s = steps_.front();
          steps_.pop_front();
          if (!s.opens) throw CameraError(s.fault, "v4l2:/dev/video0: cannot open: scripted");
          return std::make_unique<ScriptedCamera>(s.frames, s.fault);
        },
        o, log_, [this](FrameSource&) { ++on_open_calls_; });
  }
  // Frames until one with a picture, or `limit`; counts the frames without one.
  int down_frames_until_picture(ReconnectingSource& s, int limit = 100000) {
    for (int n = 0; n < limit; ++n) {
      const std::optional<Frame> f = s.next();
      if (f && !f->down) return n;
    }
    return -1;
  }
  std::deque<Step> steps_;
  int opens_ = 0;
  int on_open_calls_ = 0;
  std::ostringstream log_;
};

TEST_F(Reconnect, ALostCameraGivesFramesThatSayWhyUntilItIsBack) {
  auto s = make({{true, 2, CameraFault::kNoFrames}, {true, 5, CameraFault::kDeviceGone}});
  ASSERT_FALSE(s->next()->down);
  ASSERT_FALSE(s->next()->down);
  const std::optional<Frame> lost = s->next();
  ASSERT_TRUE(lost && lost->down);
  EXPECT_TRUE(lost->gray.empty());
  EXPECT_EQ(lost->down->fault, CameraFault::kNoFrames);
  EXPECT_EQ(lost->down->message, "v4l2:/dev/video0: scripted failure");
  EXPECT_EQ(lost->down->max_attempts, 3);
  EXPECT_GE(down_frames_until_picture(*s), 0);
  EXPECT_EQ(opens_, 2);
  EXPECT_EQ(on_open_calls_, 2) << "every opened camera is handed to on_open (exposure)";
  EXPECT_EQ(s->losses(), 1u);
  EXPECT_EQ(s->dropped(), 4u) << "the closed camera's drops are kept";
  const std::string log = log_.str();
  EXPECT_NE(log.find("ostd: camera lost: no frames: v4l2:/dev/video0: scripted failure; "
                     "attempt 1 of 3 in"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("ostd: camera back: scripted camera ("), std::string::npos) << log;
}

TEST_F(Reconnect, FailedAttemptsAreBoundedThenItThrowsWithTheLastReason) {
  auto s = make({{true, 1, CameraFault::kDeviceGone},
                 {false, 0, CameraFault::kDeviceGone},
                 {false, 0, CameraFault::kDeviceGone},
                 {false, 0, CameraFault::kWrongFormat}});
  ASSERT_FALSE(s->next()->down);
  try {
    for (int i = 0; i < 100000; ++i) s->next();
    FAIL() << "never gave up";
  } catch (const CameraError& e) {
    EXPECT_EQ(e.fault(), CameraFault::kWrongFormat);
    EXPECT_NE(std::string(e.what()).find("camera v4l2:/dev/video0: gave up after 3 attempts in"),
              std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("last: wrong format: v4l2:/dev/video0: cannot open"),
              std::string::npos)
        << e.what();
  }
  EXPECT_EQ(opens_, 4) << "the first open, then three attempts";
  const std::string log = log_.str();
  EXPECT_NE(log.find("ostd: camera lost: device gone: v4l2:/dev/video0: scripted failure; "
                     "attempt 1 of 3 in"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("; attempt 2 of 3 in"), std::string::npos) << log;
  EXPECT_NE(log.find("; attempt 3 of 3 in"), std::string::npos) << log;
}

TEST_F(Reconnect, ACameraThatFailsBeforeItsFirstFrameCountsAsAFailedAttempt) {
  // Opens every time, but never delivers: without this rule it would loop for ever.
  auto s = make({{true, 1, CameraFault::kNoFrames},
                 {true, 0, CameraFault::kNoFrames},
                 {true, 0, CameraFault::kNoFrames},
                 {true, 0, CameraFault::kNoFrames},
                 {true, 0, CameraFault::kNoFrames}});
  ASSERT_FALSE(s->next()->down);
  EXPECT_THROW(
      {
        for (int i = 0; i < 100000; ++i) s->next();
      },
      CameraError);
  EXPECT_EQ(opens_, 4);
}

TEST_F(Reconnect, ACameraMissingAtStartIsShownAndTakenWhenItAppears) {
  auto s = make({{false, 0, CameraFault::kDeviceGone}, {true, 3, CameraFault::kDeviceGone}});
  EXPECT_FALSE(s->up());
  const std::optional<Frame> f = s->next();
  ASSERT_TRUE(f && f->down);
  EXPECT_EQ(f->down->fault, CameraFault::kDeviceGone);
  EXPECT_EQ(f->down->attempt, 1);
  EXPECT_GE(down_frames_until_picture(*s), 0);
  EXPECT_TRUE(s->up());
  EXPECT_NE(log_.str().find("ostd: camera down: device gone"), std::string::npos) << log_.str();
}

TEST_F(Reconnect, WithOneAttemptAMissingCameraThrowsAtOnce) {
  EXPECT_THROW(make({{false, 0, CameraFault::kDeviceGone}}, 1), CameraError);
}

TEST_F(Reconnect, ARecoveredCameraStartsTheCountAgain) {
  // Two separate losses, each recovered after two failed attempts of three.
  auto s = make({{true, 1, CameraFault::kDeviceGone},
                 {false, 0, CameraFault::kDeviceGone},
                 {false, 0, CameraFault::kDeviceGone},
                 {true, 1, CameraFault::kDeviceGone},
                 {false, 0, CameraFault::kDeviceGone},
                 {false, 0, CameraFault::kDeviceGone},
                 {true, 1, CameraFault::kDeviceGone}});
  ASSERT_FALSE(s->next()->down);
  EXPECT_GE(down_frames_until_picture(*s), 0);
  EXPECT_GE(down_frames_until_picture(*s), 0);
  EXPECT_EQ(s->losses(), 2u);
}

}  // namespace
}  // namespace ostd::capture
