// Issue 13 from end to end, through the command line as an instructor would use it: the
// handpiece's tip calibrated on the simulated pivot (`ostd calibrate tool`), the example
// case drilled on the simulated camera off its plan by known amounts (entry 1 mm to the
// side, 5° tilt, 0.7 mm too deep, which passes within 1.5 mm of the nerve canal) and
// recorded by `ostd run`, then `ostd report` and `ostd replay` on the session file.
// The expected figures are worked out here from the script's numbers, not taken from
// ostd: the live figures and the report recover them within stated tolerances, the
// alarm is on exactly while the recorded tip is inside the margin, and the replay
// draws the run's pictures again pixel for pixel, the alarm's included.
#include <algorithm>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "daemon/sessions/session_file.hpp"
#include "tests/e2e/ostd_process.hpp"

namespace ostd::test {
namespace {

namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;

// The script (see the config below) and the example plan's numbers.
constexpr double kEntryOffsetMm = 1.0;
constexpr double kTiltDeg = 5.0;
constexpr double kDrillDepthMm = 10.7;    // along the drilled axis
constexpr double kPlannedDepthMm = 10.0;  // |apex − entry| of config/cases/example
constexpr double kSafetyMarginMm = 2.0;   // its plan's safety_margin_mm
// The hole's depth error is its depth along the planned axis less the planned one.
const double kDepthErrorMm = kDrillDepthMm * std::cos(kTiltDeg * kPi / 180) - kPlannedDepthMm;

class DrillingSession : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = make_temp_dir(::testing::UnitTest::GetInstance()->current_test_info()->name());
    const fs::path c = source_config_dir();
    const std::string common = "calibration = \"" + (c / "calibration/paper-device.yaml").string() +
                               "\"\ncase = \"" + (c / "cases/example/case.toml").string() +
                               "\"\n[tool]\nfile = \"" + (c / "tools/handpiece.toml").string() +
                               "\"\ncalibration = \"" + (dir_ / "tip.toml").string() + "\"\n";
    pivot_ = dir_ / "pivot.toml";
    write_file(pivot_, common + "[sim]\npath = \"pivot\"\n");
    drilling_ = dir_ / "drilling.toml";
    write_file(drilling_, common +
                              "[sim]\npath = \"drilling\"\nentry_offset_mm = [1.0, 0.0, 0.0]\n"
                              "drill_tilt_deg = 5.0\ndrill_depth_mm = 10.7\n"
                              "[session]\ndir = \"" +
                              (dir_ / "sessions").string() + "\"\ntrainee = \"Ida\"\n");
  }
  void TearDown() override { fs::remove_all(dir_); }

  // The sessions recorded so far, oldest first (their names begin with the UTC time).
  std::vector<fs::path> sessions() const {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir_ / "sessions")) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    return files;
  }

  static cv::Mat bgr(const fs::path& png) {
    cv::Mat picture = cv::imread(png.string(), cv::IMREAD_UNCHANGED);
    if (picture.empty() || picture.channels() != 4) return picture;
    cv::Mat out;
    cv::cvtColor(picture, out, cv::COLOR_BGRA2BGR);
    return out;
  }

  fs::path dir_, pivot_, drilling_;
};

TEST_F(DrillingSession, TheReportAndTheReplayRecoverTheScriptedDrilling) {
  const ProcessResult calibrated =
      run_ostd({"calibrate", "tool", "--config", pivot_.string(), "--input", "sim:"}, 300);
  ASSERT_EQ(calibrated.status, 0) << calibrated.out << calibrated.err;

  const ProcessResult run =
      run_ostd({"run", "--config", drilling_.string(), "--png", (dir_ / "last.png").string()}, 300);
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.err.find("guidance by the plan of"), std::string::npos) << run.err;
  ASSERT_EQ(sessions().size(), 1u);
  const fs::path session = sessions().front();
  const sessions::RecordedSession recorded = sessions::read_session(session);
  ASSERT_GT(recorded.frames.size(), 200u);

  // The live figures, as recorded. Where the tip crosses the entry plane its offset from
  // the planned axis is the entry's; the drill leans by the tilt throughout.
  std::optional<double> entry_offset_at_entry;
  double closest_mm = 1e9;
  std::vector<double> angles;
  int with_tip = 0;
  std::optional<bool> alarm_before;
  std::vector<uint64_t> fired, cleared;
  for (const sessions::FrameSample& f : recorded.frames) {
    ASSERT_TRUE(f.guidance.has_value()) << "frame " << f.frame;
    const sessions::GuidanceSample& g = *f.guidance;
    if (f.tip_case_mm) {
      ++with_tip;
      angles.push_back(g.angle_deg);
      closest_mm = std::min(closest_mm, g.nerve_mm);
      const double depth = kPlannedDepthMm - g.depth_remaining_mm;
      if (!entry_offset_at_entry && depth >= 0) entry_offset_at_entry = g.entry_offset_mm;
      // The alarm's rule: on exactly while the tip is closer than the margin.
      EXPECT_EQ(g.alarm, g.nerve_mm < kSafetyMarginMm) << "frame " << f.frame;
    }
    if (alarm_before && g.alarm != *alarm_before) (g.alarm ? fired : cleared).push_back(f.frame);
    alarm_before = g.alarm;
  }
  EXPECT_GT(with_tip, static_cast<int>(recorded.frames.size()) * 9 / 10);
  ASSERT_TRUE(entry_offset_at_entry.has_value());
  EXPECT_NEAR(*entry_offset_at_entry, kEntryOffsetMm, 0.3);
  std::sort(angles.begin(), angles.end());
  EXPECT_NEAR(angles[angles.size() / 2], kTiltDeg, 0.3);
  EXPECT_LT(closest_mm, 1.5);
  EXPECT_GT(closest_mm, 0.5);  // a pass near the canal, not into it

  // One pass inside the margin: one alarm, recorded as events at the frames it changed.
  ASSERT_EQ(fired.size(), 1u);
  ASSERT_EQ(cleared.size(), 1u);
  std::vector<std::pair<std::string, uint64_t>> events;
  for (const sessions::SessionEvent& e : recorded.events)
    if (e.kind.rfind("alarm", 0) == 0) events.emplace_back(e.kind, e.frame);
  EXPECT_EQ(events, (std::vector<std::pair<std::string, uint64_t>>{{"alarm-on", fired[0]},
                                                                   {"alarm-off", cleared[0]}}));

  // The report, against the script's figures.
  const fs::path report = dir_ / "report.png";
  const ProcessResult reported = run_ostd(
      {"report", session.string(), "--config", drilling_.string(), "--out", report.string()}, 300);
  ASSERT_EQ(reported.status, 0) << reported.err;
  const nlohmann::json j = nlohmann::json::parse(read_file(dir_ / "report.json"));
  ASSERT_TRUE(j.contains("hole")) << j.dump(2);
  const nlohmann::json& hole = j.at("hole");
  EXPECT_NEAR(hole.at("entry_deviation_mm").get<double>(), kEntryOffsetMm, 0.25) << j.dump(2);
  EXPECT_NEAR(hole.at("angle_deviation_deg").get<double>(), kTiltDeg, 0.5) << j.dump(2);
  EXPECT_NEAR(hole.at("depth_error_mm").get<double>(), kDepthErrorMm, 0.3) << j.dump(2);
  EXPECT_NEAR(j.at("closest_nerve_mm").get<double>(), closest_mm, 1e-9);
  EXPECT_EQ(j.at("alarms").get<int>(), 1);
  EXPECT_GT(j.at("within_margin_s").get<double>(), 0.1);
  EXPECT_EQ(j.at("trainee").get<std::string>(), "Ida");
  const cv::Mat page = cv::imread(report.string());
  ASSERT_FALSE(page.empty());
  EXPECT_NEAR(static_cast<double>(page.rows) / page.cols, 297.0 / 210.0, 0.01) << "A4 portrait";

  // The replay draws the run's last picture again, its guidance view included.
  const ProcessResult replay =
      run_ostd({"replay", session.string(), "--config", drilling_.string(), "--png",
                (dir_ / "replay").string(), "--from", std::to_string(recorded.frames.size() - 1)},
               300);
  ASSERT_EQ(replay.status, 0) << replay.err;
  char name[32];
  std::snprintf(name, sizeof name, "frame_%06zu.png", recorded.frames.size() - 1);
  const cv::Mat live = bgr(dir_ / "last.png"), again = bgr(dir_ / "replay" / name);
  ASSERT_FALSE(live.empty());
  ASSERT_EQ(live.size(), again.size());
  EXPECT_EQ(cv::norm(live, again, cv::NORM_INF), 0) << "the replay differs from the run";

  // A second run stopped inside the margin: its last picture has the alarm, and the
  // replay draws it again exactly.
  const uint64_t inside = (fired[0] + cleared[0]) / 2;
  const ProcessResult stopped =
      run_ostd({"run", "--config", drilling_.string(), "--frames", std::to_string(inside + 1),
                "--png", (dir_ / "alarm.png").string()},
               300);
  ASSERT_EQ(stopped.status, 0) << stopped.err;
  ASSERT_EQ(sessions().size(), 2u);
  const fs::path second = sessions().back();
  const sessions::RecordedSession short_run = sessions::read_session(second);
  ASSERT_EQ(short_run.frames.size(), inside + 1);
  ASSERT_TRUE(short_run.frames.back().guidance.has_value());
  EXPECT_TRUE(short_run.frames.back().guidance->alarm);
  const ProcessResult replay_alarm =
      run_ostd({"replay", second.string(), "--config", drilling_.string(), "--png",
                (dir_ / "replay-alarm").string(), "--from", std::to_string(inside)},
               300);
  ASSERT_EQ(replay_alarm.status, 0) << replay_alarm.err;
  std::snprintf(name, sizeof name, "frame_%06llu.png", static_cast<unsigned long long>(inside));
  const cv::Mat alarm_live = bgr(dir_ / "alarm.png"),
                alarm_again = bgr(dir_ / "replay-alarm" / name);
  ASSERT_FALSE(alarm_live.empty());
  ASSERT_EQ(alarm_live.size(), alarm_again.size());
  EXPECT_EQ(cv::norm(alarm_live, alarm_again, cv::NORM_INF), 0);
  // The alarm's red frame is at the display's edge; the last picture of the first run
  // (the tip far from the nerve again) has none, so the comparison could fail.
  const cv::Vec3b red(0, 0, 255);
  EXPECT_EQ(alarm_live.at<cv::Vec3b>(0, alarm_live.cols / 2), red);
  EXPECT_NE(live.at<cv::Vec3b>(0, live.cols / 2), red);

  // The eye view as a video a person can open: one picture per recorded frame.
  const fs::path video = dir_ / "eye.avi";
  const ProcessResult eye = run_ostd({"replay", session.string(), "--config", drilling_.string(),
                                      "--eye-view", "--video", video.string()},
                                     300);
  ASSERT_EQ(eye.status, 0) << eye.err;
  cv::VideoCapture capture(video.string());
  ASSERT_TRUE(capture.isOpened());
  EXPECT_EQ(static_cast<std::size_t>(capture.get(cv::CAP_PROP_FRAME_COUNT)),
            recorded.frames.size());
}

}  // namespace
}  // namespace ostd::test
