// A session recorded by `ostd run`, drawn again by `ostd replay` and reported on by
// `ostd report`: the replay's last picture is the one the run left on the display, pixel
// for pixel; the eye view lays the display's light over the recorded camera pictures; a
// file that is not a session is refused by name.
#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/sessions/session_file.hpp"
#include "tests/e2e/ostd_process.hpp"

namespace ostd::test {
namespace {

namespace fs = std::filesystem;

class SessionCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = make_temp_dir(::testing::UnitTest::GetInstance()->current_test_info()->name());
    config_ = dir_ / "ostd.toml";
    // The XY-table sweep moves the marker every 3 frames, so the pictures differ from
    // frame to frame and a replay of the wrong frame would show.
    write_file(config_,
               "calibration = \"" +
                   (source_config_dir() / "calibration/paper-device.yaml").string() +
                   "\"\ncase = \"" + (source_config_dir() / "cases/example/case.toml").string() +
                   "\"\n[sim]\nframes_per_step = 3\n"
                   "[display]\npng = \"" +
                   (dir_ / "run.png").string() + "\"\n[session]\ndir = \"" +
                   (dir_ / "sessions").string() + "\"\ntrainee = \"Anna\"\npicture_every = 5\n");
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path only_session() const {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir_ / "sessions")) files.push_back(e.path());
    EXPECT_EQ(files.size(), 1u);
    return files.empty() ? fs::path() : files.front();
  }

  fs::path dir_, config_;
};

TEST_F(SessionCli, AReplayDrawsTheRecordedPicturesAgain) {
  const ProcessResult run = run_ostd({"run", "--config", config_.string(), "--frames", "40"}, 300);
  ASSERT_EQ(run.status, 0) << run.err;
  const fs::path session = only_session();
  EXPECT_NE(session.filename().string().find("-Anna.sqlite"), std::string::npos) << session;
  const sessions::RecordedSession recorded = sessions::read_session(session);
  ASSERT_EQ(recorded.frames.size(), 40u);
  int tracked = 0;
  for (const auto& f : recorded.frames) tracked += f.jaw.state == sessions::BodyState::kTracking;
  EXPECT_GT(tracked, 30);
  EXPECT_EQ(recorded.picture_frames, (std::vector<uint64_t>{0, 5, 10, 15, 20, 25, 30, 35}));
  EXPECT_EQ(recorded.info_value("case_name"),
            "Example lower jaw: implant at 36, nerve canal, guide");

  const ProcessResult replay = run_ostd({"replay", session.string(), "--config", config_.string(),
                                         "--png", (dir_ / "replay").string()},
                                        300);
  ASSERT_EQ(replay.status, 0) << replay.err;
  EXPECT_NE(replay.out.find("40 of 40 frames drawn"), std::string::npos) << replay.out;
  const cv::Mat live = cv::imread((dir_ / "run.png").string(), cv::IMREAD_UNCHANGED);
  const cv::Mat again = cv::imread((dir_ / "replay/frame_000039.png").string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(live.empty());
  ASSERT_FALSE(again.empty());
  cv::Mat live_bgr = live;
  if (live.channels() == 4) cv::cvtColor(live, live_bgr, cv::COLOR_BGRA2BGR);
  ASSERT_EQ(live_bgr.size(), again.size());
  EXPECT_GT(cv::countNonZero(cv::Mat(live_bgr.reshape(1) > 0)), 100) << "nothing drawn";
  EXPECT_EQ(cv::norm(live_bgr, again, cv::NORM_INF), 0) << "the replay differs from the run";
  // A neighbouring frame's picture is not the last one: the comparison could fail.
  const cv::Mat other = cv::imread((dir_ / "replay/frame_000030.png").string(), cv::IMREAD_COLOR);
  EXPECT_GT(cv::norm(live_bgr, other, cv::NORM_INF), 0);

  const ProcessResult eye =
      run_ostd({"replay", session.string(), "--config", config_.string(), "--eye-view", "--png",
                (dir_ / "eye").string(), "--from", "20", "--to", "24"},
               300);
  ASSERT_EQ(eye.status, 0) << eye.err;
  EXPECT_NE(eye.out.find("5 of 40 frames drawn, 5 eye views"), std::string::npos) << eye.out;
  const cv::Mat view = cv::imread((dir_ / "eye/frame_000020.png").string(), cv::IMREAD_COLOR);
  ASSERT_EQ(view.cols, 640);
  ASSERT_EQ(view.rows, 480);
  // The camera's grey picture with the overlay's colour added: some pixels are not grey.
  std::vector<cv::Mat> bgr;
  cv::split(view, bgr);
  EXPECT_GT(cv::countNonZero(cv::abs(bgr[2] - bgr[0]) > 40), 200);

  // The report of a session without a drill: the page, the tracking figures, no hole.
  const ProcessResult report = run_ostd({"report", session.string(), "--config", config_.string(),
                                         "--out", (dir_ / "report.pdf").string()});
  ASSERT_EQ(report.status, 0) << report.err;
  EXPECT_NE(report.err.find("no hole to measure"), std::string::npos) << report.err;
  EXPECT_EQ(read_file(dir_ / "report.pdf").rfind("%PDF-", 0), 0u);
  const std::string json = read_file(dir_ / "report.json");
  EXPECT_NE(json.find("\"frames\": 40"), std::string::npos) << json;
  EXPECT_NE(json.find("\"hole\": null"), std::string::npos) << json;
  EXPECT_NE(json.find("\"trainee\": \"Anna\""), std::string::npos) << json;
}

TEST_F(SessionCli, AFileThatIsNotASessionIsRefusedByName) {
  write_file(dir_ / "notes.sqlite", "not a database at all\n");
  const ProcessResult r = run_ostd({"replay", (dir_ / "notes.sqlite").string(), "--config",
                                    config_.string(), "--png", (dir_ / "out").string()});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("notes.sqlite: not a session file"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace ostd::test
