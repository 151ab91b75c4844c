// The session file: what is written is read back, other tools read it, and a full disk, a
// cap, a killed writer or a file of something else are each met with a clear message and
// a readable file.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <string>

#include <Eigen/Geometry>

#include "daemon/common/error.hpp"
#include "daemon/sessions/session_file.hpp"
#include "tests/capture/temp_dir.hpp"

namespace ostd::sessions {
namespace {

using capture::testing::TempDir;

Eigen::Matrix4d random_pose(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  Eigen::Quaterniond q(u(rng), u(rng), u(rng), u(rng));
  q.normalize();
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = q.toRotationMatrix();
  T.topRightCorner<3, 1>() << 100 * u(rng), 100 * u(rng), 300 + 100 * u(rng);
  return T;
}

FrameSample sample(uint64_t n, std::mt19937& rng) {
  FrameSample f;
  f.frame = n;
  f.t_capture_us = 1'000'000 + static_cast<int64_t>(n) * 33'333;
  f.t_present_us = n % 3 == 0 ? 0 : f.t_capture_us + 25'000;
  f.jaw.state = n % 5 == 4 ? BodyState::kLost : BodyState::kTracking;
  if (f.jaw.state != BodyState::kLost) {
    f.jaw.T_cam_body = random_pose(rng);
    f.T_cam_case_drawn = random_pose(rng);
  }
  f.tool.state = n % 7 == 6 ? BodyState::kLowConfidence : BodyState::kTracking;
  f.tool.T_cam_body = random_pose(rng);
  if (n % 2 == 0) {
    f.tip_case_mm = Eigen::Vector3d(1.5 * n, -2.0, 20.0 - 0.1 * n);
    f.axis_case = Eigen::Vector3d(0, 0.6, -0.8);
    f.guidance = GuidanceSample{0.25 * n, 5.0, 10.0 - n, 3.0 - 0.1 * n, n > 20};
  } else if (n % 3 == 0) {
    // The tip not seen: no figures, the alarm as it was held.
    f.guidance = GuidanceSample{0, 0, 0, 0, n > 20};
  }
  f.brightness = 0.1 * static_cast<double>(n % 10);
  return f;
}

void expect_pose_near(const std::optional<Eigen::Matrix4d>& a,
                      const std::optional<Eigen::Matrix4d>& b, uint64_t n) {
  ASSERT_EQ(a.has_value(), b.has_value()) << "frame " << n;
  if (a) {
    EXPECT_LT((*a - *b).cwiseAbs().maxCoeff(), 1e-12) << "frame " << n;
  }
}

TEST(SessionFile, WhatIsWrittenIsReadBack) {
  TempDir dir;
  const auto file = dir / "s.sqlite";
  std::mt19937 rng(7);
  std::vector<FrameSample> written;
  {
    SessionWriter w(file, {{"trainee", "anna"}, {"case_name", "Example"}});
    for (uint64_t n = 0; n < 600; ++n) {
      written.push_back(sample(n, rng));
      ASSERT_TRUE(w.add(written.back()));
      if (n == 30) {
        ASSERT_TRUE(w.add(SessionEvent{written.back().t_capture_us, n, "alarm-on", "2.0 mm"}));
      }
      if (n % 100 == 0) {
        ASSERT_TRUE(w.add_picture(n, {0xff, 0xd8, static_cast<unsigned char>(n)}));
      }
    }
    EXPECT_EQ(w.problem(), "");
  }
  const RecordedSession s = read_session(file);
  EXPECT_EQ(s.info_value("trainee"), "anna");
  EXPECT_EQ(s.info_value("case_name"), "Example");
  EXPECT_TRUE(s.info_value(kInfoStartedUtc).has_value());
  EXPECT_TRUE(s.info_value(kInfoEndedUtc).has_value());
  EXPECT_FALSE(s.info_value(kInfoStopped).has_value());
  ASSERT_EQ(s.frames.size(), written.size());
  for (std::size_t i = 0; i < written.size(); ++i) {
    const FrameSample& a = written[i];
    const FrameSample& b = s.frames[i];
    EXPECT_EQ(b.frame, a.frame);
    EXPECT_EQ(b.t_capture_us, a.t_capture_us);
    EXPECT_EQ(b.t_present_us, a.t_present_us);
    EXPECT_EQ(b.jaw.state, a.jaw.state);
    EXPECT_EQ(b.tool.state, a.tool.state);
    expect_pose_near(b.jaw.T_cam_body, a.jaw.T_cam_body, a.frame);
    expect_pose_near(b.T_cam_case_drawn, a.T_cam_case_drawn, a.frame);
    expect_pose_near(b.tool.T_cam_body, a.tool.T_cam_body, a.frame);
    ASSERT_EQ(b.tip_case_mm.has_value(), a.tip_case_mm.has_value());
    ASSERT_EQ(b.guidance.has_value(), a.guidance.has_value());
    if (a.guidance && a.tip_case_mm) {
      EXPECT_EQ(*b.tip_case_mm, *a.tip_case_mm);
      EXPECT_EQ(*b.axis_case, *a.axis_case);
      EXPECT_EQ(b.guidance->nerve_mm, a.guidance->nerve_mm);
      EXPECT_EQ(b.guidance->alarm, a.guidance->alarm);
    }
    EXPECT_DOUBLE_EQ(b.brightness, a.brightness);
  }
  ASSERT_EQ(s.events.size(), 1u);
  EXPECT_EQ(s.events[0].kind, "alarm-on");
  EXPECT_EQ(s.events[0].frame, 30u);
  EXPECT_EQ(s.picture_frames, (std::vector<uint64_t>{0, 100, 200, 300, 400, 500}));
  EXPECT_EQ(read_picture(file, 300), (std::vector<unsigned char>{0xff, 0xd8, 300 % 256}));
  EXPECT_TRUE(read_picture(file, 301).empty());
}

// Python's own sqlite3 module, which shares nothing with ostd, reads the documented tables.
TEST(SessionFile, AnotherToolReadsTheDocumentedTables) {
  TempDir dir;
  const auto file = dir / "s.sqlite";
  std::mt19937 rng(3);
  FrameSample f2;
  {
    SessionWriter w(file, {{"trainee", "ben"}});
    for (uint64_t n = 0; n < 10; ++n) {
      const FrameSample f = sample(n, rng);
      if (n == 2) f2 = f;
      w.add(f);
    }
  }
  const std::string script = dir.path() / "read.py";
  std::ofstream(script) << "import sqlite3, sys\n"
                           "db = sqlite3.connect(sys.argv[1])\n"
                           "n, = db.execute('SELECT count(*) FROM frames').fetchone()\n"
                           "x, st = db.execute('SELECT jaw_x, tool_state FROM frames WHERE "
                           "frame = 2').fetchone()\n"
                           "t, = db.execute(\"SELECT value FROM info WHERE key = "
                           "'trainee'\").fetchone()\n"
                           "h, = db.execute('SELECT count(*) FROM frames WHERE alarm IS NOT "
                           "NULL AND entry_offset_mm IS NULL').fetchone()\n"
                           "print(n, '%.9f' % x, st, t, h)\n";
  const std::string cmd = "python3 " + script + " " + file.string();
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  char line[256] = {};
  ASSERT_NE(fgets(line, sizeof line, p), nullptr);
  EXPECT_EQ(pclose(p), 0);
  char x[64];
  std::snprintf(x, sizeof x, "%.9f", (*f2.jaw.T_cam_body)(0, 3));
  // Frames 3 and 9 held the alarm without the tip: NULL figures.
  EXPECT_EQ(std::string(line), "10 " + std::string(x) + " tracking ben 2\n");
}

TEST(SessionFile, ACapReachedStopsTheRecordingAndKeepsWhatWasWritten) {
  TempDir dir;
  const auto file = dir / "s.sqlite";
  std::mt19937 rng(1);
  WriterOptions options;
  options.max_bytes = 256 * 1024;
  uint64_t accepted = 0;
  {
    SessionWriter w(file, {}, options);
    for (uint64_t n = 0; n < 20000 && w.problem().empty(); ++n) {
      if (!w.add(sample(n, rng))) break;
      ++accepted;
      if (n % 200 == 0) w.flush();
    }
    w.flush();
    EXPECT_NE(w.problem().find("full"), std::string::npos) << w.problem();
    EXPECT_NE(w.problem().find(file.string()), std::string::npos) << w.problem();
    EXPECT_FALSE(w.add(sample(0, rng)));
  }
  const RecordedSession s = read_session(file);
  EXPECT_GT(s.frames.size(), 200u);
  EXPECT_LT(s.frames.size(), accepted);
  for (std::size_t i = 0; i < s.frames.size(); ++i) ASSERT_EQ(s.frames[i].frame, i);
}

// A real file system that fills up: a 512 KiB tmpfs (root only; skipped elsewhere).
TEST(SessionFile, AFullDiskStopsTheRecordingAndKeepsWhatWasWritten) {
  TempDir dir;
  const auto mnt = dir / "small";
  std::filesystem::create_directory(mnt);
  if (mount("tmpfs", mnt.c_str(), "tmpfs", 0, "size=512k") != 0)
    GTEST_SKIP() << "cannot mount a small tmpfs here (needs root): " << std::strerror(errno);
  const auto file = mnt / "s.sqlite";
  std::mt19937 rng(2);
  {
    SessionWriter w(file, {});
    for (uint64_t n = 0; n < 50000; ++n) {
      if (!w.add(sample(n, rng))) break;
      if (n % 100 == 0) w.flush();
    }
    w.flush();
    EXPECT_NE(w.problem().find("full"), std::string::npos) << w.problem();
  }
  const std::size_t frames = read_session(file).frames.size();
  umount2(mnt.c_str(), MNT_DETACH);
  EXPECT_GT(frames, 100u);
}

// The writer's process killed mid-session (a power cut to the daemon): everything
// flushed before the kill is there, and the file opens.
TEST(SessionFile, AKilledWriterLeavesAReadableFile) {
  TempDir dir;
  const auto file = dir / "s.sqlite";
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    std::mt19937 rng(5);
    auto* w = new SessionWriter(file, {{"trainee", "cut"}});
    for (uint64_t n = 0; n < 500; ++n) w->add(sample(n, rng));
    w->flush();
    for (uint64_t n = 500; n < 1000; ++n) w->add(sample(n, rng));
    kill(getpid(), SIGKILL);
  }
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));
  const RecordedSession s = read_session(file);
  EXPECT_GE(s.frames.size(), 500u);
  EXPECT_EQ(s.info_value("trainee"), "cut");
  EXPECT_FALSE(s.info_value(kInfoEndedUtc).has_value());
}

std::string message_of(const std::filesystem::path& file) {
  try {
    read_session(file);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

void sql(const std::filesystem::path& file, const char* statements) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(file.c_str(), &db), SQLITE_OK);
  EXPECT_EQ(sqlite3_exec(db, statements, nullptr, nullptr, nullptr), SQLITE_OK)
      << sqlite3_errmsg(db);
  sqlite3_close(db);
}

TEST(SessionFile, FilesThatAreNotSessionsAreNamedAndExplained) {
  TempDir dir;
  EXPECT_NE(message_of(dir / "none.sqlite").find("no such session file"), std::string::npos);

  const auto text = dir / "text.sqlite";
  std::ofstream(text) << "frame,t\n0,1\n";
  const std::string m1 = message_of(text);
  EXPECT_NE(m1.find(text.string()), std::string::npos) << m1;
  EXPECT_NE(m1.find("not a session file"), std::string::npos) << m1;

  const auto other = dir / "other.sqlite";
  sql(other, "CREATE TABLE t(x); INSERT INTO t VALUES(1);");
  EXPECT_NE(message_of(other).find("not an ostd session file"), std::string::npos);

  std::mt19937 rng(9);
  const auto newer = dir / "newer.sqlite";
  { SessionWriter w(newer, {}); }
  sql(newer, "PRAGMA user_version = 99;");
  EXPECT_NE(message_of(newer).find("session format 99, newer"), std::string::npos);

  const auto bad_state = dir / "state.sqlite";
  {
    SessionWriter w(bad_state, {});
    w.add(sample(0, rng));
  }
  sql(bad_state, "UPDATE frames SET tool_state = 'maybe' WHERE frame = 0;");
  const std::string m2 = message_of(bad_state);
  EXPECT_NE(m2.find("frame 0: tool_state: state \"maybe\""), std::string::npos) << m2;

  const auto bad_pose = dir / "pose.sqlite";
  {
    SessionWriter w(bad_pose, {});
    w.add(sample(0, rng));
  }
  sql(bad_pose, "UPDATE frames SET jaw_qw = 3 WHERE frame = 0;");
  const std::string m3 = message_of(bad_pose);
  EXPECT_NE(m3.find("frame 0: the pose in jaw_x..jaw_qz is not"), std::string::npos) << m3;

  try {
    SessionWriter again(bad_pose, {});
    ADD_FAILURE() << "an existing file was taken";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("exists already"), std::string::npos);
  }
}

}  // namespace
}  // namespace ostd::sessions
