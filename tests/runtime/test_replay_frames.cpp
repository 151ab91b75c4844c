// Every picture the frame loop shows is one a replay draws again, pixel for pixel: the
// example case drilled on the simulated camera with the guidance view, and the camera
// down for a few frames inside the nerve's margin (the "no camera" pictures with their
// message, and the alarm cleared while nothing is known of the tip). The loop's records
// and events are replayed in the same process on the same display, so any difference is
// a picture the record does not explain.
#include <algorithm>
#include <atomic>
#include <filesystem>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "daemon/capture/sim_source.hpp"
#include "daemon/capture/sim_tool.hpp"
#include "daemon/config/tool_parser.hpp"
#include "daemon/runtime/drill_guide.hpp"
#include "daemon/runtime/frame_loop.hpp"
#include "daemon/runtime/session.hpp"
#include "daemon/sessions/replay.hpp"
#include "overlay/display.hpp"
#include "overlay/renderer.hpp"

namespace ostd::runtime {
namespace {

namespace fs = std::filesystem;
const fs::path kSourceDir = OSTD_SOURCE_DIR;

// The camera of `inner`, down for the pictures [from, to): each says so, as a
// reconnecting source does while it opens a lost device again (tests/vm has the real one).
class DownBetween : public capture::FrameSource {
 public:
  DownBetween(capture::FrameSource& inner, uint64_t from, uint64_t to)
      : inner_(inner), from_(from), to_(to) {}
  std::optional<capture::Frame> next() override {
    const uint64_t n = count_++;
    if (n < from_ || n >= to_) return inner_.next();
    capture::Frame f;
    f.down = capture::CameraDown{capture::CameraFault::kDeviceGone, "/dev/video0: no such device",
                                 static_cast<int>(n - from_), 5};
    return f;
  }
  std::string describe() const override { return inner_.describe(); }

 private:
  capture::FrameSource& inner_;
  uint64_t from_, to_, count_ = 0;
};

struct Shown {
  std::vector<sessions::FrameSample> frames;
  std::vector<sessions::SessionEvent> events;
  std::vector<cv::Mat> pictures;
};

class ReplayFrames : public ::testing::Test {
 protected:
  void SetUp() override {
    session_ = std::make_unique<Session>(load_session(kSourceDir / "config" / "ostd.toml"));
    const config::Parsed<config::Tool> tool = config::parse_tool_file(
        kSourceDir / "config" / "tools" / "handpiece.toml", session_->config.tracking.dictionary);
    ASSERT_TRUE(tool.value.has_value());
    tool_ = capture::SimTool::from(*tool.value, session_->case_description.plan);
    display_ = overlay::open_offscreen_display(session_->calibration.display_width,
                                               session_->calibration.display_height);
    renderer_ = std::make_unique<overlay::Renderer>(*display_, session_->scene);
  }

  // The scripted drilling (1 mm, 5°, 0.7 mm deep: inside the margin near the bottom),
  // with the camera down for the pictures [down_from, down_to).
  Shown run(uint64_t down_from, uint64_t down_to) {
    config::SimConfig sim = session_->config.sim;
    sim.path = "drilling";
    sim.frames_per_step = 5;
    sim.entry_offset_mm = {1.0, 0.0, 0.0};
    sim.drill_tilt_deg = 5.0;
    sim.drill_depth_mm = 10.7;
    capture::SimSource camera(session_->config.camera, sim, session_->config.tracking,
                              session_->case_description.markers, &*tool_);
    DownBetween source(camera, down_from, down_to);
    tracking::MarkerTracker tracker(session_->config.tracking, session_->calibration.camera,
                                    session_->calibration.distortion,
                                    tracking::tracker_options(session_->config.tracking),
                                    session_->case_description.markers, tool_->markers);
    const config::CasePlan& plan = *session_->case_description.plan;
    const overlay::SceneObject* canal = nullptr;
    for (const auto& o : session_->scene)
      if (o.name == plan.nerve_object) canal = &o;
    DrillGuide guide(
        ToolTip{tool_->tip_tool, tool_->axis_tool}, plan,
        guidance::NerveSurface(canal->mesh.positions, canal->mesh.indices, canal->T_marker_object));
    Shown shown;
    LoopOptions options;
    options.filter = session_->config.filter;
    options.drill_guide = &guide;
    options.on_frame = [&](const sessions::FrameSample& s, const capture::Frame*) {
      shown.frames.push_back(s);
      shown.pictures.push_back(display_->read_pixels().clone());
    };
    options.on_event = [&](const sessions::SessionEvent& e) { shown.events.push_back(e); };
    const std::atomic<bool> stop{false};
    run_frame_loop(source, tracker, session_->calibration, *display_, *renderer_, options, stop);
    return shown;
  }

  std::unique_ptr<Session> session_;
  std::optional<capture::SimTool> tool_;
  std::unique_ptr<overlay::Display> display_;
  std::unique_ptr<overlay::Renderer> renderer_;
};

TEST_F(ReplayFrames, EveryPictureIsDrawnAgainFromItsRecordCameraDownIncluded) {
  // Where the tip is inside the margin, from a run without the camera going down.
  const Shown straight = run(0, 0);
  std::vector<uint64_t> inside;
  for (const sessions::FrameSample& f : straight.frames)
    if (f.guidance && f.guidance->alarm) inside.push_back(f.frame);
  ASSERT_GE(inside.size(), 6u) << "the drilling never came inside the margin";
  const uint64_t from = inside[inside.size() / 2 - 1], to = from + 3;

  const Shown shown = run(from, to);
  ASSERT_EQ(shown.frames.size(), straight.frames.size() + 3);
  std::vector<std::pair<std::string, uint64_t>> events;
  for (const sessions::SessionEvent& e : shown.events) events.emplace_back(e.kind, e.frame);
  // The alarm goes with the camera and comes back with it, the tip still inside.
  const auto at = [&](const std::string& kind, uint64_t frame) {
    return std::find(events.begin(), events.end(), std::pair{kind, frame}) != events.end();
  };
  EXPECT_TRUE(at("no-camera", from)) << ::testing::PrintToString(events);
  EXPECT_TRUE(at("alarm-off", from)) << ::testing::PrintToString(events);
  EXPECT_TRUE(at("camera", to)) << ::testing::PrintToString(events);
  EXPECT_TRUE(at("alarm-on", to)) << ::testing::PrintToString(events);
  for (uint64_t n = from; n < to; ++n) {
    EXPECT_EQ(shown.frames[n].jaw.state, sessions::BodyState::kNoCamera);
    EXPECT_FALSE(shown.frames[n].guidance.has_value());
  }

  sessions::RecordedSession recorded;
  recorded.file = "in-memory";
  recorded.frames = shown.frames;
  recorded.events = shown.events;
  sessions::ReplayOptions replay;
  replay.plan = session_->case_description.plan;
  std::vector<uint64_t> differing;
  int guidance_pictures = 0;
  replay.on_picture = [&](uint64_t frame, const cv::Mat& rgba) {
    const cv::Mat& live = shown.pictures.at(frame);
    if (cv::norm(live, rgba, cv::NORM_INF) != 0) differing.push_back(frame);
  };
  std::ostringstream log;
  const sessions::ReplaySummary summary =
      sessions::replay_session(recorded, session_->calibration, *display_, *renderer_, replay, log);
  EXPECT_EQ(summary.drawn, shown.frames.size());
  EXPECT_EQ(differing, std::vector<uint64_t>{}) << "pictures the replay draws otherwise";
  for (const sessions::FrameSample& f : shown.frames) guidance_pictures += f.tip_case_mm ? 1 : 0;
  EXPECT_GT(guidance_pictures, static_cast<int>(shown.frames.size()) * 3 / 4);
  // The comparison can fail: the "no camera" picture is not the one before it.
  EXPECT_GT(cv::norm(shown.pictures[from], shown.pictures[from - 1], cv::NORM_INF), 0);
  EXPECT_GT(cv::norm(shown.pictures[from], shown.pictures[from + 1], cv::NORM_INF), 0)
      << "the message names the attempt";
}

}  // namespace
}  // namespace ostd::runtime
