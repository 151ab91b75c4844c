// The frame loop with the handpiece: every frame's record handed out through
// LoopOptions::on_frame on the simulated camera's scripted drilling (the plan filled in
// here), checked against the poses the frames were rendered with and the script's truth;
// and `ostd calibrate tool` on the simulated pivot, stored with its history, and refused
// with a reason for a swing too narrow.
#include <atomic>
#include <cmath>
#include <fstream>
#include <sstream>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "daemon/calibration/calibration_file.hpp"
#include "daemon/capture/sim_source.hpp"
#include "daemon/capture/sim_tool.hpp"
#include "daemon/commands/calibrate_tool_command.hpp"
#include "daemon/config/tool_parser.hpp"
#include "daemon/model/transform.hpp"
#include "daemon/runtime/drill_guide.hpp"
#include "daemon/runtime/frame_loop.hpp"
#include "daemon/tracking/marker_tracker.hpp"
#include "overlay/display.hpp"
#include "overlay/renderer.hpp"
#include "tests/config/temp_dir.hpp"

namespace ostd::runtime {
namespace {

namespace fs = std::filesystem;
const fs::path kSourceDir = OSTD_SOURCE_DIR;
using commands::calibrate_tool;
using commands::CalibrateToolArgs;
constexpr double kDeg = 180.0 / 3.14159265358979323846;

config::Tool shipped_tool() {
  const config::Parsed<config::Tool> parsed =
      config::parse_tool_file(kSourceDir / "config" / "tools" / "handpiece.toml", "DICT_4X4_50");
  EXPECT_TRUE(parsed.value.has_value());
  return *parsed.value;
}

// A pilot hole 12 mm deep on the jaw's plate beside its marker, straight into it.
config::CasePlan plan() {
  config::CasePlan p;
  p.entry_mm = {30.0, -45.0, 0.0};
  p.apex_mm = {30.0, -45.0, -12.0};
  p.diameter_mm = 4.0;
  p.length_mm = 12.0;
  return p;
}

TEST(ToolFrames, EveryFrameHandsOutTheJawTheToolAndTheTip) {
  config::CameraConfig cam;
  config::SimConfig sim;
  sim.path = "drilling";
  sim.frames_per_step = 4;  // 68 frames
  const config::TrackingConfig tracking;
  const capture::SimTool tool = capture::SimTool::from(shipped_tool(), plan());
  capture::SimSource source(cam, sim, tracking, {}, &tool);
  const model::Calibration calibration =
      calibration::load_calibration(kSourceDir / "config" / "calibration" / "paper-device.yaml");
  tracking::MarkerTracker tracker(tracking, calibration.camera, calibration.distortion,
                                  tracking::tracker_options(tracking), {}, tool.markers);
  std::unique_ptr<overlay::Display> display =
      overlay::open_offscreen_display(calibration.display_width, calibration.display_height);
  overlay::Renderer renderer(*display, {});
  LoopOptions options;
  options.filter.enabled = false;  // the measured poses, to compare with the truth
  // The truth's tip, and no nerve: the tip is recorded, without figures.
  DrillGuide guide(ToolTip{tool.tip_tool, tool.axis_tool}, plan(), std::nullopt);
  options.drill_guide = &guide;
  std::vector<sessions::FrameSample> samples;
  options.on_frame = [&](const sessions::FrameSample& s, const capture::Frame* camera) {
    ASSERT_NE(camera, nullptr);
    EXPECT_EQ(camera->sequence, s.frame);  // no camera down: pictures are frames
    samples.push_back(s);
  };
  const std::atomic<bool> stop{false};
  const LoopSummary summary =
      run_frame_loop(source, tracker, calibration, *display, renderer, options, stop);

  ASSERT_EQ(samples.size(), 68u);
  const auto tracked = [](const sessions::BodySample& b) {
    return b.state == sessions::BodyState::kTracking ||
           b.state == sessions::BodyState::kLowConfidence;
  };
  EXPECT_EQ(summary.tool_tracked,
            static_cast<uint64_t>(std::count_if(samples.begin(), samples.end(),
                                                [&](const auto& s) { return tracked(s.tool); })));
  const capture::DrillingScript script = capture::drilling_script(sim, plan());
  int jaw = 0, both = 0;
  double worst_tip_mm = 0, worst_axis_deg = 0, worst_bottom_mm = 0;
  for (const sessions::FrameSample& s : samples) {
    EXPECT_GE(s.t_present_us, s.t_capture_us);
    EXPECT_FALSE(s.guidance.has_value());  // no nerve, no figures
    jaw += tracked(s.jaw);
    EXPECT_EQ(tracked(s.tool), s.tool.T_cam_body.has_value());
    if (!tracked(s.jaw) || !tracked(s.tool)) {
      EXPECT_FALSE(s.tip_case_mm.has_value());
      continue;
    }
    ++both;
    ASSERT_TRUE(s.tip_case_mm && s.axis_case);
    const Eigen::Matrix4d T_case_tool =
        model::invert_rigid(*source.pose_at(s.frame)) * *source.tool_pose_at(s.frame);
    const Eigen::Vector3d tip_truth = model::transform_point(T_case_tool, tool.tip_tool);
    worst_tip_mm = std::max(worst_tip_mm, (*s.tip_case_mm - tip_truth).norm());
    // The drilled axis is the script's: the plan tilted by 5°.
    worst_axis_deg = std::max(
        worst_axis_deg, std::acos(std::clamp(s.axis_case->dot(script.axis), -1.0, 1.0)) * kDeg);
    EXPECT_NEAR(std::acos(std::clamp(s.axis_case->dot(script.planned_axis), -1.0, 1.0)) * kDeg, 5.0,
                1.5);
    // Held at the bottom: the tip where the script put it.
    const double at = static_cast<double>(s.frame) / 68.0;
    if (at > capture::DrillingScript::kDrilled + 0.02 && at < capture::DrillingScript::kHeld)
      worst_bottom_mm = std::max(worst_bottom_mm, (*s.tip_case_mm - script.bottom).norm());
  }
  std::printf(
      "drilling: %d of %zu frames with both bodies; tip error max %.2f mm, axis %.2f deg, "
      "bottom %.2f mm\n",
      both, samples.size(), worst_tip_mm, worst_axis_deg, worst_bottom_mm);
  EXPECT_EQ(jaw, 68);
  EXPECT_GE(both, 60);
  EXPECT_LT(worst_tip_mm, 2.0);
  EXPECT_LT(worst_axis_deg, 1.5);
  EXPECT_LT(worst_bottom_mm, 2.0);
  // The script's own figures: 1 mm entry offset, 5° tilt, the plan's 12 mm depth.
  EXPECT_NEAR((script.entry - script.planned_entry).norm(), 1.0, 1e-12);
  EXPECT_NEAR(script.tilt_deg, 5.0, 1e-12);
  EXPECT_NEAR(script.depth_mm, 12.0, 1e-12);
}

class CalibrateTool : public ::testing::Test {
 protected:
  // A config of the shipped files with the tool, the simulated pivot and its calibration
  // in this test's folder.
  fs::path config(const std::string& sim_extra) const {
    const fs::path c = kSourceDir / "config";
    std::ostringstream text;
    text << "calibration = \"" << (c / "calibration" / "paper-device.yaml").string() << "\"\n"
         << "case = \"" << (c / "cases" / "example" / "case.toml").string() << "\"\n"
         << "[sim]\npath = \"pivot\"\nframes_per_step = 5\n"
         << sim_extra << "[tool]\nfile = \"" << (c / "tools" / "handpiece.toml").string()
         << "\"\ncalibration = \"tip.toml\"\n";
    return dir.write("ostd.toml", text.str());
  }
  config::test_support::TempDir dir;
};

TEST_F(CalibrateTool, StoresTheTipItMeasuredWithHistory) {
  CalibrateToolArgs args;
  args.config = config("");
  args.input = "sim:";
  std::ostringstream out, err;
  ASSERT_EQ(calibrate_tool(args, out, err), 0) << out.str() << err.str();
  EXPECT_NE(out.str().find("wrote " + (dir.path() / "tip.toml").string()), std::string::npos)
      << out.str();
  const config::Parsed<config::ToolCalibration> cal =
      config::parse_tool_calibration_file(dir.path() / "tip.toml");
  ASSERT_TRUE(cal.value.has_value());
  const Eigen::Vector3d tip(cal.value->tip_mm[0], cal.value->tip_mm[1], cal.value->tip_mm[2]);
  const config::Tool tool = shipped_tool();
  const Eigen::Vector3d truth((*tool.tip_mm)[0], (*tool.tip_mm)[1], (*tool.tip_mm)[2]);
  std::printf("calibrate tool on sim: tip error %.3f mm, RMS %.3f mm, %d frames\n",
              (tip - truth).norm(), cal.value->rms_mm, cal.value->frames);
  EXPECT_LT((tip - truth).norm(), 1.0);
  EXPECT_EQ(cal.value->tool, tool.name);
  EXPECT_LT(cal.value->rms_mm, 1.0);
  // Again: the first one stays in history.
  ASSERT_EQ(calibrate_tool(args, out, err), 0) << err.str();
  int history = 0;
  for (const auto& e : fs::directory_iterator(dir.path() / "history")) {
    history += e.path().extension() == ".toml";
  }
  EXPECT_EQ(history, 2);
}

TEST_F(CalibrateTool, RefusesASwingTooNarrowAndWritesNothing) {
  CalibrateToolArgs args;
  args.config = config("swing_deg = 3.0\n");
  args.input = "sim:";
  std::ostringstream out, err;
  EXPECT_EQ(calibrate_tool(args, out, err), 1);
  EXPECT_NE(err.str().find("refused, nothing written"), std::string::npos) << err.str();
  EXPECT_NE(err.str().find("about any axis across it"), std::string::npos) << err.str();
  EXPECT_FALSE(fs::exists(dir.path() / "tip.toml"));
}

TEST_F(CalibrateTool, RefusesAResidualAboveTheConfiguredLimit) {
  CalibrateToolArgs args;
  args.config = config("noise_sigma = 6.0\n");
  // A limit no tracked pose can keep: the message names it.
  std::string text;
  {
    std::ifstream in(args.config);
    std::stringstream s;
    s << in.rdbuf();
    text = s.str() + "max_rms_mm = 0.01\n";
  }
  args.config = dir.write("ostd.toml", text);
  args.input = "sim:";
  std::ostringstream out, err;
  EXPECT_EQ(calibrate_tool(args, out, err), 1);
  EXPECT_NE(err.str().find("above the limit of 0.01 mm"), std::string::npos) << err.str();
  EXPECT_FALSE(fs::exists(dir.path() / "tip.toml"));
}

}  // namespace
}  // namespace ostd::runtime
