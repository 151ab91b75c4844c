// Issue 9 through the command line: every input class that crashed, hung or slipped
// through, as a user meets it. Each run is bounded by timeout(1) (ostd_process), so a
// hang fails here as 124 instead of stalling CI; a crash shows as 128 + signal.
#include <gtest/gtest.h>

#include <sys/stat.h>

#include <filesystem>
#include <string>

#include "tests/e2e/ostd_process.hpp"

namespace ostd::test {
namespace {

namespace fs = std::filesystem;

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

class BadInput : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = make_temp_dir(::testing::UnitTest::GetInstance()->current_test_info()->name());
    paper_ = read_file(source_config_dir() / "calibration/paper-device.yaml");
    fs::create_directories(dir_ / "calibration");
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path write(const std::string& name, const std::string& text) {
    write_file(dir_ / name, text);
    return dir_ / name;
  }
  // A config naming `calibration` (relative to dir_) and the shipped case; `extra` after.
  fs::path config(const std::string& calibration, const std::string& extra = "") {
    return write("ostd.toml",
                 "calibration = \"" + (dir_ / calibration).string() + "\"\n" + "case = \"" +
                     (source_config_dir() / "cases/example/case.toml").string() + "\"\n" + extra);
  }
  // check-config on a config whose calibration is `text`: its exit status and stdout.
  ProcessResult check_calibration(const std::string& text) {
    write("calibration/current.yaml", text);
    return run_ostd({"check-config", config("calibration/current.yaml").string()}, 60);
  }

  fs::path dir_;
  std::string paper_;
};

const std::string kDeep =
    "%YAML:1.0\n---\nx: " + std::string(40000, '[') + std::string(40000, ']') + "\n";

TEST_F(BadInput, ADeeplyNestedCalibrationIsRefusedNotCrashedOn) {
  const ProcessResult r = check_calibration(kDeep);
  EXPECT_EQ(r.status, 1) << r.out << r.err;
  const std::string cal = (dir_ / "calibration/current.yaml").string();
  EXPECT_NE(r.out.find((dir_ / "ostd.toml").string() + ":1: calibration: " + cal +
                       ":3: nested more than 16 levels deep"),
            std::string::npos)
      << r.out;
}

// On every restart, and in `calibration list`, a broken current file or history entry
// crashed ostd even with a good history entry; now the daemon takes the good one.
TEST_F(BadInput, TheDaemonStartsOnTheLastGoodCalibrationWhenTheCurrentOneIsDeep) {
  write("calibration/current.yaml", paper_);
  const fs::path cfg = config("calibration/current.yaml");
  fs::create_directories(dir_ / "calibration/history");
  write("calibration/history/20260101T000000.000000Z-paper-table-1.yaml", paper_);
  write("calibration/history/20260102T000000.000000Z-deep.yaml", kDeep);
  write("calibration/current.yaml", kDeep);

  // Listed with the refusals named (exit 1: the current file is refused), not a crash.
  const ProcessResult list = run_ostd({"calibration", "list", "--config", cfg.string()});
  EXPECT_EQ(list.status, 1) << list.out << list.err;
  EXPECT_NE(list.out.find("20260101T000000.000000Z-paper-table-1"), std::string::npos) << list.out;
  EXPECT_NE(list.err.find("skipped " + (dir_ / "calibration/history").string() +
                          "/20260102T000000.000000Z-deep.yaml:3: nested more than 16 levels"),
            std::string::npos)
      << list.err;

  const ProcessResult run = run_ostd({"run", "--config", cfg.string(), "--frames", "3"}, 120);
  EXPECT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.err.find("20260101T000000.000000Z-paper-table-1.yaml"), std::string::npos)
      << run.err;
}

TEST_F(BadInput, CheckConfigSaysInvalidForWhatRunWouldRefuse) {
  // A calibration of a camera at another size than the config's camera.
  ProcessResult r = check_calibration(replaced(paper_, "image_width: 640", "image_width: 1280"));
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("camera.width × camera.height is 640×480 but the calibration "),
            std::string::npos)
      << r.out;
  const ProcessResult run =
      run_ostd({"run", "--config", (dir_ / "ostd.toml").string(), "--frames", "1"});
  EXPECT_EQ(run.status, 1);
  EXPECT_NE(run.err.find("camera.width × camera.height is 640×480 but the calibration "),
            std::string::npos)
      << run.err;
  // A scale factor that overflows the depth of Eq. 10, a display beyond GL, a key twice,
  // a wrapped integer.
  r = check_calibration(replaced(paper_, "scale_factor: 4.71428", "scale_factor: 1e300"));
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("scale_factor: expected a number > 0 and at most 1000"), std::string::npos)
      << r.out;
  r = check_calibration(replaced(paper_, "display_width: 430", "display_width: 20000"));
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("display_width: expected an integer from 1 to 4096, got 20000"),
            std::string::npos)
      << r.out;
  r = check_calibration(paper_ + "display_width: 430\n");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("display_width: written twice in one mapping"), std::string::npos) << r.out;
  r = check_calibration(replaced(paper_, "display_width: 430", "display_width: 4294967297"));
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("integer 4294967297 is out of range"), std::string::npos) << r.out;
}

TEST_F(BadInput, CheckConfigRefusesALayoutTheSimulatedCameraCannotShow) {
  write("calibration/current.yaml", paper_);
  std::string board = read_file(source_config_dir() / "cases/example/board.toml");
  // The board's meshes are the example case's, named relative to its folder.
  const fs::path example = source_config_dir() / "cases/example";
  for (const char* mesh : {"jaw.ply", "nerve_canal.ply", "implant.ply", "surgical_guide.ply"}) {
    fs::copy_file(example / mesh, dir_ / mesh);
  }
  board = replaced(board, "rotation_deg = [0.0, 0.0, 90.0]", "rotation_deg = [0.0, 0.0, 45.0]");
  write("board.toml", board);
  const fs::path cfg =
      write("ostd.toml", "calibration = \"" + (dir_ / "calibration/current.yaml").string() +
                             "\"\ncase = \"board.toml\"\n");
  const ProcessResult r = run_ostd({"check-config", cfg.string()});
  EXPECT_EQ(r.status, 1) << r.out << r.err;
  EXPECT_NE(r.out.find(cfg.string() + ":2: case: "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("turned"), std::string::npos) << r.out;
}

TEST_F(BadInput, AFifoOrDevZeroAsTheConfigOrTheCaseIsRefusedAtOnce) {
  ASSERT_EQ(::mkfifo((dir_ / "fifo.toml").c_str(), 0600), 0);
  ProcessResult r = run_ostd({"check-config", (dir_ / "fifo.toml").string()}, 30);
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(r.out, (dir_ / "fifo.toml").string() +
                       ": cannot read config file: not a regular file (a FIFO)\n");
  r = run_ostd({"check-config", "/dev/zero"}, 30);
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(r.out, "/dev/zero: cannot read config file: not a regular file (a character device)\n");
  r = run_ostd({"run", "--config", (dir_ / "fifo.toml").string(), "--frames", "1"}, 30);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("not a regular file (a FIFO)"), std::string::npos) << r.err;

  write("calibration/current.yaml", paper_);
  const fs::path cfg =
      write("case-fifo.toml", "calibration = \"" + (dir_ / "calibration/current.yaml").string() +
                                  "\"\ncase = \"fifo.toml\"\n");
  r = run_ostd({"check-config", cfg.string()}, 30);
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(r.out, (dir_ / "fifo.toml").string() +
                       ": cannot read case file: not a regular file (a FIFO)\n");
}

TEST_F(BadInput, AMeshThatIsAFifoIsRefusedNotWaitedFor) {
  write("calibration/current.yaml", paper_);
  ASSERT_EQ(::mkfifo((dir_ / "jaw.ply").c_str(), 0600), 0);
  write("case.toml", "name = \"c\"\n[[object]]\nname = \"jaw\"\nmesh = \"jaw.ply\"\n");
  const fs::path cfg =
      write("ostd.toml", "calibration = \"calibration/current.yaml\"\ncase = \"case.toml\"\n");
  const ProcessResult r = run_ostd({"check-config", cfg.string()}, 30);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find((dir_ / "case.toml").string() + ":4: object[0].mesh: mesh " +
                       (dir_ / "jaw.ply").string() + " is not a regular file"),
            std::string::npos)
      << r.out;
}

// A config line of 50 000 spaces overflowed the stack in check-config's std::regex.
TEST_F(BadInput, ALongBlankLineInTheConfigIsJustBlank) {
  write("calibration/current.yaml", paper_);
  const fs::path cfg = config("calibration/current.yaml", std::string(50000, ' ') + "\n");
  const ProcessResult r = run_ostd({"check-config", cfg.string()});
  EXPECT_EQ(r.status, 0) << r.out << r.err;
}

// `--input ""` fell back to the config's source without a word.
TEST_F(BadInput, AnEmptyInputIsRefusedNotReplacedByTheConfigsSource) {
  write("calibration/current.yaml", paper_);
  const fs::path cfg = config("calibration/current.yaml");
  for (const char* command : {"run", "track"}) {
    const ProcessResult r =
        run_ostd({command, "--config", cfg.string(), "--input", "", "--frames", "1"});
    EXPECT_EQ(r.status, 1) << command << ": " << r.err;
    EXPECT_NE(r.err.find("--input: expected sim:, v4l2:/dev/videoN, libcamera:[CAMERA], images:DIR "
                         "or video:FILE, got "
                         "\"\" (unknown scheme)"),
              std::string::npos)
        << command << ": " << r.err;
  }
}

TEST_F(BadInput, APoseBehindTheCameraOrDamagedIsRefusedNotRenderedEmpty) {
  write("calibration/current.yaml", paper_);
  const fs::path cfg = config("calibration/current.yaml");
  const std::string behind = "{\"T_cam_marker\": [1,0,0,0, 0,1,0,0, 0,0,1,-400, 0,0,0,1]}";
  const fs::path pose = write("behind.json", behind);
  const fs::path png = dir_ / "out.png";
  ProcessResult r = run_ostd(
      {"render", "--config", cfg.string(), "--pose", pose.string(), "--out", png.string()});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find(pose.string() + ": T_cam_marker puts the marker at z = -400 mm, not in "
                                       "front of the camera"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(png));
  const fs::path twice = write("twice.json", "{\"T_cam_marker\": [], \"T_cam_marker\": []}");
  r = run_ostd(
      {"render", "--config", cfg.string(), "--pose", twice.string(), "--out", png.string()});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("key \"T_cam_marker\" written twice"), std::string::npos) << r.err;
  r = run_ostd({"render", "--config", cfg.string(), "--pose", "/dev/zero", "--out", png.string()});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("/dev/zero: cannot read pose file: not a regular file"), std::string::npos)
      << r.err;
}

}  // namespace
}  // namespace ostd::test
