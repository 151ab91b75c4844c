// The running daemon picks up a new calibration without a restart, and keeps drawing
// with the one it has when the new file is refused. `ostd run` on the simulated headset,
// run until stopped, while the test replaces its calibration file the ways a person or a
// tool does: renamed into place (the store, save_calibration), written in place (cp,
// an editor), corrupt, and made for another camera resolution.
#include <gtest/gtest.h>

#include <sys/stat.h>

#include <chrono>
#include <filesystem>
#include <regex>
#include <string>
#include <thread>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tests/e2e/ostd_process.hpp"

namespace ostd::test {
namespace {

namespace fs = std::filesystem;

// Generous: a loaded CI machine renders llvmpipe frames slowly, and nothing here is a
// measurement of speed.
constexpr int kTimeoutS = 60;

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

std::string escaped(const std::string& s) {
  return std::regex_replace(s, std::regex(R"([.^$|()\[\]{}*+?\\])"), R"(\$&)");
}

// As every atomic writer does: a whole new file renamed over the old name.
void replace_atomically(const fs::path& file, const std::string& text) {
  const fs::path temp = file.parent_path() / ("." + file.filename().string() + ".test-tmp");
  write_file(temp, text);
  fs::rename(temp, file);
}

// Lit pixels of the overlay picture (the green channel: the jaw, the canal and the guide
// all have some), or -1 while the picture is not there.
int lit_pixels(const fs::path& png) {
  const cv::Mat picture = cv::imread(png.string(), cv::IMREAD_COLOR);
  if (picture.empty()) return -1;
  cv::Mat green;
  cv::extractChannel(picture, green, 1);
  return cv::countNonZero(green);
}

// Waits, bounded, for the picture the daemon keeps rewriting to satisfy `ok`.
template <class Pred>
int wait_for_picture(const fs::path& png, Pred ok) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(kTimeoutS);
  int lit = -1;
  while (std::chrono::steady_clock::now() < deadline) {
    lit = lit_pixels(png);
    if (lit >= 0 && ok(lit)) return lit;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return lit;
}

class HotReload : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = make_temp_dir(::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_ / "calibration");
    calibration_ = dir_ / "calibration" / "current.yaml";
    paper_ = read_file(source_config_dir() / "calibration/paper-device.yaml");
    write_file(calibration_, paper_);
    png_ = dir_ / "display.png";
    // A marker held still, so that the picture changes only when the calibration does; looped,
    // because the static path is 255 frames (4 s) and a loaded machine takes longer than that.
    config_ = dir_ / "ostd.toml";
    write_file(config_, "calibration = \"" + calibration_.string() + "\"\n" + "case = \"" +
                            (source_config_dir() / "cases/example/case.toml").string() +
                            "\"\n"
                            "[camera]\nfps = 60\nloop = true\n"
                            "[sim]\npath = \"static\"\n"
                            "[display]\npng = \"" +
                            png_.string() +
                            "\"\npng_every = 5\n"
                            "[run]\nstatus_interval_s = 0.25\n");
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path dir_, calibration_, png_, config_;
  std::string paper_;
};

TEST_F(HotReload, ANewCalibrationIsTakenAndABadOneRefusedWhileTheDaemonKeepsRunning) {
  BackgroundOstd ostd({"run", "--config", config_.string(), "--frames", "0"}, dir_ / "stderr");
  const std::string file = escaped(calibration_.string());
  const std::string status_line = "ostd: [0-9.]+ fps \\| tracking";

  std::size_t at = ostd.wait_for_stderr(status_line, kTimeoutS);
  ASSERT_NE(at, std::string::npos) << "the daemon did not start tracking:\n" << ostd.err();
  const int before = wait_for_picture(png_, [](int lit) { return lit > 0; });
  ASSERT_GT(before, 100) << "no overlay drawn with the paper's calibration";
  EXPECT_EQ(ostd.err().find("calibration reloaded"), std::string::npos)
      << "an unchanged file is not reloaded at start-up:\n"
      << ostd.err();

  // 1. Renamed into place, twice the paper's scale factor: the eye depth doubles (Eq. 10),
  // so the overlay is drawn at half the size, about a quarter of the pixels.
  replace_atomically(calibration_,
                     replaced(paper_, "scale_factor: 4.71428", "scale_factor: 9.42856"));
  at = ostd.wait_for_stderr(
      "ostd: calibration reloaded from " + file + " \\(method paper-table-1, date 2026-12-14\\)\n",
      kTimeoutS, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();
  const int smaller = wait_for_picture(png_, [&](int lit) { return lit < before / 2; });
  EXPECT_LT(smaller, before / 2) << "the picture does not show the new scale factor";
  EXPECT_GT(smaller, 0);

  // 2. A corrupt file (cut short): refused, and the one in use stays.
  replace_atomically(calibration_, paper_.substr(0, paper_.size() / 2));
  at = ostd.wait_for_stderr(
      "ostd: calibration " + file + " refused: [^\n]+; keeping the previous one\n", kTimeoutS, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();
  // 3. Incompatible: made for another camera resolution than the running camera's.
  replace_atomically(calibration_, replaced(paper_, "image_width: 640", "image_width: 1280"));
  at = ostd.wait_for_stderr("ostd: calibration " + file +
                                " refused: image_width × image_height: made at 1280×480 but the "
                                "camera runs at 640×480[^\n]*; keeping the previous one\n",
                            kTimeoutS, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();
  // 4. A schema version from the future.
  replace_atomically(calibration_, replaced(paper_, "schema_version: 1", "schema_version: 99"));
  at = ostd.wait_for_stderr("ostd: calibration " + file +
                                " refused: schema_version: unknown version 99[^\n]*; keeping the "
                                "previous one\n",
                            kTimeoutS, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();

  // Still running, still tracking, still drawing with the scale factor of step 1.
  at = ostd.wait_for_stderr(status_line, kTimeoutS, at);
  ASSERT_NE(at, std::string::npos) << "no status line after the refusals:\n" << ostd.err();
  const int kept = lit_pixels(png_);
  EXPECT_GT(kept, 0);
  EXPECT_LT(kept, before / 2) << "the refused files changed the picture";

  // 5. Written in place (IN_CLOSE_WRITE rather than a rename), with other intrinsics: the
  // tracker is rebuilt for them and tracking goes on. Both focal lengths grow by 1.8 %, which
  // the simulated camera's picture explains as the marker 1.8 % further away; fx alone would
  // make its square a rectangle, which the outline check rightly doubts.
  write_file(calibration_, replaced(replaced(paper_, "520.7812, -0.1944", "530.25, -0.1944"),
                                    "520.6107", "530.0764"));
  at = ostd.wait_for_stderr("ostd: calibration reloaded from " + file, kTimeoutS, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();
  at = ostd.wait_for_stderr("ostd: [0-9.]+ fps \\| tracking [1-9][0-9]*/", kTimeoutS, at);
  ASSERT_NE(at, std::string::npos) << "tracking stopped with the new intrinsics:\n" << ostd.err();

  EXPECT_EQ(ostd.terminate(), 0) << ostd.err();
  EXPECT_NE(ostd.err().find("ostd: stopped after"), std::string::npos) << ostd.err();
}

// What can be pushed at a running daemon besides a calibration: a file nested 40 000
// levels deep (it crashed the daemon), a key written twice, a FIFO renamed into place (a
// read would block the frame loop), and the whole calibration folder renamed away and
// made again (the watcher followed the old folder). The daemon refuses each with a line,
// keeps drawing, and takes a good file in the new folder.
TEST_F(HotReload, WhateverIsPushedTheDaemonKeepsRunningAndFollowsThePath) {
  BackgroundOstd ostd({"run", "--config", config_.string(), "--frames", "0"}, dir_ / "stderr");
  const std::string file = escaped(calibration_.string());
  const std::string status_line = "ostd: [0-9.]+ fps \\| tracking [1-9]";
  std::size_t at = ostd.wait_for_stderr(status_line, kTimeoutS);
  ASSERT_NE(at, std::string::npos) << "the daemon did not start tracking:\n" << ostd.err();
  const std::string refused = "ostd: calibration " + file + " refused: ";

  replace_atomically(calibration_, "%YAML:1.0\n---\nx: " + std::string(40000, '[') +
                                       std::string(40000, ']') + "\n");
  at = ostd.wait_for_stderr(refused +
                                "line 3: nested more than 16 levels deep[^\n]*; keeping "
                                "the previous one\n",
                            kTimeoutS, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();

  replace_atomically(calibration_, paper_ + "scale_factor: 9.0\n");
  at = ostd.wait_for_stderr(refused + "line [0-9]+: scale_factor: written twice", kTimeoutS, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();

  const fs::path fifo = dir_ / "calibration" / ".fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  fs::rename(fifo, calibration_);
  at = ostd.wait_for_stderr(refused + "cannot read calibration: not a regular file \\(a FIFO\\)",
                            kTimeoutS, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();
  at = ostd.wait_for_stderr(status_line, kTimeoutS, at);
  ASSERT_NE(at, std::string::npos) << "the frame loop stopped:\n" << ostd.err();

  // The folder renamed away and made again, with a good calibration of another scale.
  fs::rename(dir_ / "calibration", dir_ / "calibration.old");
  fs::create_directory(dir_ / "calibration");
  replace_atomically(calibration_,
                     replaced(paper_, "scale_factor: 4.71428", "scale_factor: 9.42856"));
  at = ostd.wait_for_stderr("ostd: calibration reloaded from " + file, kTimeoutS, at);
  ASSERT_NE(at, std::string::npos) << "the new folder was not followed:\n" << ostd.err();
  at = ostd.wait_for_stderr(status_line, kTimeoutS, at);
  ASSERT_NE(at, std::string::npos) << ostd.err();

  EXPECT_EQ(ostd.terminate(), 0) << ostd.err();
}

}  // namespace
}  // namespace ostd::test
