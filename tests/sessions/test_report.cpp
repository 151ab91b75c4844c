// The report's figures from a session made in the test, with known times, states and a
// pass under the margin; the page and the figures beside it are written and readable.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/common/error.hpp"
#include "daemon/sessions/report.hpp"
#include "tests/capture/temp_dir.hpp"

namespace ostd::sessions {
namespace {

// 10 s at 25 fps: the jaw lost in frames 25–37 (0.52 s), the drill in 50–74 (1.0 s), the nerve
// distance falling 5 → 0.5 mm and back (V shape, lowest at 6 s). As the frame loop
// records it: guidance in every frame, its figures and the tip only while both bodies
// are tracked, the alarm held in between.
RecordedSession made_session(double margin) {
  RecordedSession s;
  s.file = "made.sqlite";
  bool alarm = false;
  for (int i = 0; i < 250; ++i) {
    FrameSample f;
    f.frame = static_cast<uint64_t>(i);
    f.t_capture_us = 5'000'000 + i * 40'000;
    const double t = i * 0.04;
    f.jaw.state = i >= 25 && i <= 37 ? BodyState::kLost : BodyState::kTracking;
    f.tool.state = i >= 50 && i <= 74 ? BodyState::kLost : BodyState::kTracking;
    GuidanceSample g;
    if (f.jaw.state == BodyState::kTracking && f.tool.state == BodyState::kTracking) {
      g.nerve_mm = 0.5 + std::abs(t - 6.0) * 1.125;
      alarm = g.nerve_mm < margin;
      g.entry_offset_mm = 0.1 * t;
      g.angle_deg = 5;
      g.depth_remaining_mm = 10 - t;
      f.tip_case_mm = Eigen::Vector3d(0, 0, 10 - t);
      f.axis_case = -Eigen::Vector3d::UnitZ();
    }
    g.alarm = alarm;
    f.guidance = g;
    s.frames.push_back(f);
  }
  return s;
}

TEST(Report, FiguresComeFromTheFrames) {
  const RecordedSession s = made_session(2.0);
  const SessionFigures f = session_figures(s);
  EXPECT_EQ(f.frames, 250u);
  EXPECT_NEAR(f.duration_s, 10.0, 1e-9);
  EXPECT_NEAR(f.jaw_lost_s, 0.52, 1e-9);
  EXPECT_NEAR(f.tool_lost_s, 1.0, 1e-9);
  ASSERT_TRUE(f.closest_nerve_mm.has_value());
  EXPECT_NEAR(*f.closest_nerve_mm, 0.5, 1e-9);
  EXPECT_NEAR(f.closest_nerve_at_s, 6.0, 1e-9);
  // nerve < 2 when |t − 6| < 1.333…: t in (4.667, 7.333): frames 117..183, 67 frames.
  EXPECT_NEAR(f.within_margin_s, 67 * 0.04, 1e-9);
  EXPECT_EQ(f.alarms, 1);
}

TEST(Report, AGapInTheGuidanceEndsAnAlarm) {
  RecordedSession s = made_session(2.0);
  s.frames[150].guidance.reset();  // t = 6.0: no guidance at all (the camera down)
  const SessionFigures f = session_figures(s);
  EXPECT_EQ(f.alarms, 2);
}

TEST(Report, ADrillNotSeenKeepsTheAlarmAndGivesNoDistance) {
  RecordedSession s = made_session(2.0);
  // t = 6.0: the drill not seen for a frame inside the margin: its figures read 0 (NULL
  // in the file) and are not the closest approach; the alarm it holds is the same one.
  s.frames[150].tip_case_mm.reset();
  s.frames[150].axis_case.reset();
  s.frames[150].guidance->nerve_mm = 0;
  const SessionFigures f = session_figures(s);
  EXPECT_EQ(f.alarms, 1);
  ASSERT_TRUE(f.closest_nerve_mm.has_value());
  EXPECT_NEAR(*f.closest_nerve_mm, 0.5 + 0.04 * 1.125, 1e-9);
  EXPECT_NEAR(f.within_margin_s, 67 * 0.04, 1e-9);
}

TEST(Report, ThePageAndTheFiguresAreWritten) {
  capture::testing::TempDir dir;
  const RecordedSession s = made_session(2.0);
  ReportInput in;
  in.session = &s;
  in.figures = session_figures(s);
  in.hole = HoleFigures{1.02, 1.5, 5.1, -0.3};
  in.trainee = "anna";
  in.case_name = "Example";
  write_report(in, dir / "r.png");
  const cv::Mat page = cv::imread((dir / "r.png").string());
  ASSERT_FALSE(page.empty());
  EXPECT_EQ(page.cols, 1239);
  EXPECT_EQ(page.rows, 1754);
  // Not a blank page: the plots' lines and the text darken a good share of it.
  cv::Mat gray;
  cv::cvtColor(page, gray, cv::COLOR_BGR2GRAY);
  EXPECT_GT(cv::countNonZero(gray < 128), 5000);

  std::ifstream json_file(dir / "r.json");
  const nlohmann::json j = nlohmann::json::parse(json_file);
  EXPECT_EQ(j["trainee"], "anna");
  EXPECT_DOUBLE_EQ(j["hole"]["entry_deviation_mm"].get<double>(), 1.02);
  EXPECT_EQ(j["alarms"], 1);
  std::stringstream csv;
  csv << std::ifstream(dir / "r.csv").rdbuf();
  EXPECT_NE(csv.str().find("entry deviation,1.02,mm\n"), std::string::npos) << csv.str();
  EXPECT_NE(csv.str().find("alarms,1,\n"), std::string::npos) << csv.str();
  std::stringstream frames;
  frames << std::ifstream(dir / "r-frames.csv").rdbuf();
  const std::string per_frame = frames.str();
  EXPECT_EQ(std::count(per_frame.begin(), per_frame.end(), '\n'), 251);

  write_report(in, dir / "r.pdf");
  std::ifstream pdf(dir / "r.pdf");
  std::string magic(5, '\0');
  pdf.read(magic.data(), 5);
  EXPECT_EQ(magic, "%PDF-");
}

TEST(Report, AnotherExtensionIsRefusedByName) {
  capture::testing::TempDir dir;
  const RecordedSession s = made_session(2.0);
  ReportInput in;
  in.session = &s;
  try {
    write_report(in, dir / "r.docx");
    FAIL() << "written";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("r.docx: the report is written as .pdf or .png"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace ostd::sessions
