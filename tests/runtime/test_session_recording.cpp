// Where the daemon's sessions go, what makes room for a new one, and a recording that
// cannot start or stops never being more than a line in the log.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <sstream>

#include <opencv2/core.hpp>

#include "daemon/runtime/session_recording.hpp"
#include "daemon/sessions/session_file.hpp"
#include "tests/capture/temp_dir.hpp"

namespace ostd::runtime {
namespace {

namespace fs = std::filesystem;
using capture::testing::TempDir;

void write_bytes(const fs::path& file, std::size_t n) {
  std::ofstream(file) << std::string(n, 'x');
}

TEST(SessionRecording, FileNamesAreTheStartAndTheTraineeReducedToSafeLetters) {
  EXPECT_EQ(session_file_name("20261217T001500Z", "Anna Müller/../x"),
            "20261217T001500Z-Anna_Mllerx.sqlite");
  EXPECT_EQ(session_file_name("20261217T001500Z", "trainee-07"),
            "20261217T001500Z-trainee-07.sqlite");
  EXPECT_EQ(session_file_name("20261217T001500Z", ""), "20261217T001500Z.sqlite");
}

TEST(SessionRecording, TheOldestSessionsGoUntilTheFolderFits) {
  TempDir dir;
  write_bytes(dir / "20260101T000000Z-a.sqlite", 1000);
  write_bytes(dir / "20260101T000000Z-a.sqlite-wal", 500);
  write_bytes(dir / "20260102T000000Z-b.sqlite", 1000);
  write_bytes(dir / "20260103T000000Z-c.sqlite", 1000);
  write_bytes(dir / "notes.txt", 5000);
  const auto removed = prune_sessions(dir.path(), 2000, 400);
  ASSERT_EQ(removed.size(), 2u);
  EXPECT_EQ(removed[0].filename(), "20260101T000000Z-a.sqlite");
  EXPECT_EQ(removed[1].filename(), "20260102T000000Z-b.sqlite");
  EXPECT_FALSE(fs::exists(dir / "20260101T000000Z-a.sqlite-wal"));
  EXPECT_TRUE(fs::exists(dir / "20260103T000000Z-c.sqlite"));
  EXPECT_TRUE(fs::exists(dir / "notes.txt"));
}

TEST(SessionRecording, WithoutAFolderNothingIsRecordedAndTheLogSaysSo) {
  unsetenv("STATE_DIRECTORY");
  config::SessionConfig config;
  std::ostringstream log;
  EXPECT_EQ(SessionRecording::start(config, {}, log), nullptr);
  EXPECT_NE(log.str().find("not recorded (no session.dir, and no $STATE_DIRECTORY)"),
            std::string::npos)
      << log.str();
  config.record = false;
  config.dir = "/tmp";
  std::ostringstream quiet;
  EXPECT_EQ(SessionRecording::start(config, {}, quiet), nullptr);
  EXPECT_EQ(quiet.str(), "");
}

TEST(SessionRecording, ASessionUnderTheStateDirectoryKeepsFramesAndEveryNthPicture) {
  TempDir dir;
  setenv("STATE_DIRECTORY", dir.path().c_str(), 1);
  config::SessionConfig config;
  config.trainee = "ben";
  config.picture_every = 4;
  std::ostringstream log;
  fs::path file;
  {
    auto recording = SessionRecording::start(config, {{"case_name", "Example"}}, log);
    unsetenv("STATE_DIRECTORY");
    ASSERT_NE(recording, nullptr) << log.str();
    file = recording->file();
    EXPECT_EQ(file.parent_path(), dir / "sessions");
    const cv::Mat gray(48, 64, CV_8UC1, cv::Scalar(90));
    // Numbered by the recording: a frame loop started again counts from 0 again.
    for (uint64_t n = 0; n < 10; ++n) {
      sessions::FrameSample s;
      s.frame = n % 5;
      s.t_capture_us = static_cast<int64_t>(n) * 1000;
      recording->frame(s, gray);
      if (n == 4) recording->event(4500, "press", "brightness up");
    }
  }
  const sessions::RecordedSession s = sessions::read_session(file);
  EXPECT_EQ(s.frames.size(), 10u);
  EXPECT_EQ(s.picture_frames, (std::vector<uint64_t>{0, 4, 8}));
  EXPECT_EQ(s.info_value("trainee"), "ben");
  EXPECT_EQ(s.info_value("case_name"), "Example");
  for (uint64_t n = 0; n < s.frames.size(); ++n) EXPECT_EQ(s.frames[n].frame, n);
  ASSERT_EQ(s.events.size(), 1u);
  EXPECT_EQ(s.events[0].detail, "brightness up");
  EXPECT_EQ(s.events[0].frame, 5u);
  EXPECT_NE(log.str().find("recording to " + file.string() + " (trainee ben)"), std::string::npos)
      << log.str();
}

}  // namespace
}  // namespace ostd::runtime
