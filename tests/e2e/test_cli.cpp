// End-to-end tests of the ostd binary: every subcommand as a user or a script calls it,
// on the simulated headset and the offscreen display, and every kind of bad input.
#include <gtest/gtest.h>

#include <regex>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tests/e2e/ostd_process.hpp"

namespace ostd::test {
namespace {

namespace fs = std::filesystem;

// A config for tests: the shipped calibration and case, everything else from the
// defaults unless `extra` says otherwise. fps 240 only speeds up the pacing of sim:.
std::string test_config(const std::string& extra = "") {
  const fs::path cfg = source_config_dir();
  return "calibration = \"" + (cfg / "calibration/paper-device.yaml").string() + "\"\n" +
         "case = \"" + (cfg / "cases/example/case.toml").string() + "\"\n" + extra;
}

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = make_temp_dir(::testing::UnitTest::GetInstance()->current_test_info()->name());
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path write(const std::string& name, const std::string& text) {
    write_file(dir_ / name, text);
    return dir_ / name;
  }
  fs::path dir_;
};

TEST_F(Cli, HelpOnEverySubcommandAndVersion) {
  for (const std::string sub : {"run", "check-config", "track", "render"}) {
    const ProcessResult r = run_ostd({sub, "--help"});
    EXPECT_EQ(r.status, 0) << sub;
    EXPECT_NE(r.out.find("Usage"), std::string::npos) << sub << ": " << r.out;
  }
  const ProcessResult v = run_ostd({"--version"});
  EXPECT_EQ(v.status, 0);
  EXPECT_NE(v.out.find("ostd "), std::string::npos) << v.out;
  EXPECT_EQ(run_ostd({}).status, 2) << "a subcommand is required";
  EXPECT_EQ(run_ostd({"launch"}).status, 2) << "unknown subcommands are usage errors";
}

TEST_F(Cli, ShippedConfigIsValid) {
  const ProcessResult r = run_ostd({"check-config", (source_config_dir() / "ostd.toml").string()});
  EXPECT_EQ(r.status, 0) << r.out << r.err;
  EXPECT_EQ(r.out, "");
}

TEST_F(Cli, CheckConfigReportsEveryProblemAsFileLine) {
  const fs::path file = write("bad.toml", test_config("[camera]\n"
                                                      "width = 99999\n"
                                                      "colour = \"red\"\n"));
  const ProcessResult r = run_ostd({"check-config", file.string()});
  EXPECT_EQ(r.status, 1);
  std::istringstream lines(r.out);
  std::string line;
  int count = 0;
  const std::regex form("^" + file.string() + ":[0-9]+: .+");
  while (std::getline(lines, line)) {
    EXPECT_TRUE(std::regex_match(line, form)) << line;
    ++count;
  }
  EXPECT_EQ(count, 2) << r.out;
  EXPECT_NE(r.out.find(file.string() + ":4: camera.width"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(file.string() + ":5: "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("colour"), std::string::npos) << r.out;
}

TEST_F(Cli, CheckConfigReportsABrokenCalibrationAtTheLineThatNamesIt) {
  const fs::path calib = write("broken.yaml", "%YAML:1.0\ncamera_matrix: [1, 2\n");
  const fs::path file =
      write("ostd.toml", "# a box\ncalibration = \"" + calib.string() + "\"\ncase = \"" +
                             (source_config_dir() / "cases/example/case.toml").string() + "\"\n");
  const ProcessResult r = run_ostd({"check-config", file.string()});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find(file.string() + ":2: calibration: " + calib.string()), std::string::npos)
      << r.out;
}

TEST_F(Cli, RunOnTheSimulatedHeadsetTracksAndWritesThePicture) {
  // loop: the XY-table sweep is 255 frames, so 300 also proves the path starts again.
  const fs::path config = write("ostd.toml", test_config("[camera]\nfps = 240\nloop = true\n"));
  const fs::path png = dir_ / "display.png";
  const ProcessResult r =
      run_ostd({"run", "--config", config.string(), "--frames", "300", "--png", png.string()}, 300);
  ASSERT_EQ(r.status, 0) << r.err;
  // At 240 fps pacing and a status line a second there is at least one status line.
  EXPECT_TRUE(
      std::regex_search(r.err, std::regex("ostd: [0-9.]+ fps \\| tracking [0-9]+/[0-9]+ "
                                          "\\(low confidence [0-9]+, rejected [0-9]+\\) \\| "
                                          "latency p50 [0-9.]+ ms p99 [0-9.]+ ms")))
      << r.err;
  std::smatch m;
  ASSERT_TRUE(
      std::regex_search(r.err, m, std::regex("stopped after ([0-9]+) frames.*tracked ([0-9]+)")))
      << r.err;
  EXPECT_EQ(std::stoi(m[1]), 300);
  // The default sim path keeps the whole marker in view with mild noise: every frame tracks.
  EXPECT_GE(std::stoi(m[2]), 297) << r.err;
  const cv::Mat picture = cv::imread(png.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(picture.empty()) << "no picture at " << png;
  EXPECT_EQ(picture.cols, 430);
  EXPECT_EQ(picture.rows, 240);
  cv::Mat gray;
  cv::extractChannel(picture, gray, 1);
  EXPECT_GT(cv::countNonZero(gray), 50) << "the overlay is drawn in the picture";
}

TEST_F(Cli, TrackPrintsOneJsonObjectPerFrameWithTheTruth) {
  const fs::path config = write("ostd.toml", test_config());
  const ProcessResult r = run_ostd(
      {"track", "--config", config.string(), "--input", "sim:", "--frames", "20", "--json"});
  ASSERT_EQ(r.status, 0) << r.err;
  std::istringstream lines(r.out);
  std::string line;
  int n = 0;
  while (std::getline(lines, line)) {
    const nlohmann::json j = nlohmann::json::parse(line);
    EXPECT_EQ(j.at("frame").get<int>(), n);
    EXPECT_GT(j.at("t_capture_us").get<long long>(), 0);
    ASSERT_TRUE(j.at("detected").get<bool>()) << line;
    EXPECT_EQ(j.at("marker_ids"), nlohmann::json::array({0}));
    const auto& T = j.at("T_cam_marker");
    const auto& truth = j.at("T_cam_marker_truth");
    ASSERT_EQ(T.size(), 16u);
    ASSERT_EQ(truth.size(), 16u);
    // Translation (entries 3, 7, 11): see tests/tracking for the justified bounds; here
    // only that the CLI carries the tracker's result and the truth it was made with.
    EXPECT_NEAR(T[3].get<double>(), truth[3].get<double>(), 1.0);
    EXPECT_NEAR(T[7].get<double>(), truth[7].get<double>(), 1.0);
    EXPECT_NEAR(T[11].get<double>(), truth[11].get<double>(), 5.0);
    ++n;
  }
  EXPECT_EQ(n, 20);
}

TEST_F(Cli, RunFallsBackToTheLastGoodCalibrationWhenTheCurrentOneIsCorrupt) {
  const fs::path store = dir_ / "calibration";
  fs::create_directories(store / "history");
  const fs::path good = store / "history" / "20260101T000000.000000Z-paper-table-1.yaml";
  fs::copy_file(source_config_dir() / "calibration/paper-device.yaml", good);
  write_file(store / "current.yaml", "%YAML:1.0\ncamera_matrix: !!opencv-matrix\n  rows: 3\n");
  const fs::path config =
      write("ostd.toml", "calibration = \"" + (store / "current.yaml").string() + "\"\ncase = \"" +
                             (source_config_dir() / "cases/example/case.toml").string() + "\"\n");
  const ProcessResult r = run_ostd({"run", "--config", config.string(), "--frames", "5"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("calibration refused: " + (store / "current.yaml").string()),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("using " + good.string()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("tracked 5"), std::string::npos) << r.err;
  // check-config still reports the broken file: falling back is for the running box.
  EXPECT_EQ(run_ostd({"check-config", config.string()}).status, 1);
}

// The example case on its marker board: every frame tracked with all four markers, and
// the start line says the case has a layout.
TEST_F(Cli, RunAndTrackTheExampleCaseOnItsMarkerBoard) {
  const fs::path cfg = source_config_dir();
  const fs::path config =
      write("ostd.toml", "calibration = \"" + (cfg / "calibration/paper-device.yaml").string() +
                             "\"\ncase = \"" + (cfg / "cases/example/board.toml").string() +
                             "\"\n[camera]\nfps = 240.0\n");
  const ProcessResult run = run_ostd({"run", "--config", config.string(), "--frames", "30"});
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.err.find("4 markers in a layout"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("tracked 30 (100 %"), std::string::npos) << run.err;

  const ProcessResult track = run_ostd(
      {"track", "--config", config.string(), "--input", "sim:", "--frames", "3", "--json"});
  ASSERT_EQ(track.status, 0) << track.err;
  std::istringstream lines(track.out);
  std::string line;
  int frames = 0;
  while (std::getline(lines, line)) {
    const nlohmann::json j = nlohmann::json::parse(line);
    ASSERT_TRUE(j.at("detected").get<bool>()) << line;
    EXPECT_EQ(j.at("markers_used").get<int>(), 4) << line;
    EXPECT_FALSE(j.at("ambiguous").get<bool>()) << line;
    ++frames;
  }
  EXPECT_EQ(frames, 3);
}

// A frame without the marker: nothing of the case is drawn, only the red "lost" square
// in the top-left corner (overlay/renderer.hpp), so the trainee knows why.
TEST_F(Cli, ALostMarkerShowsTheLostIndicatorAndNothingElse) {
  const fs::path images = dir_ / "frames";
  fs::create_directories(images);
  ASSERT_TRUE(
      cv::imwrite((images / "0000.png").string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(128))));
  const fs::path config = write("ostd.toml", test_config());
  const fs::path png = dir_ / "display.png";
  const ProcessResult r =
      run_ostd({"run", "--config", config.string(), "--input", "images:" + images.string(),
                "--frames", "1", "--png", png.string()});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("tracked 0"), std::string::npos) << r.err;
  const cv::Mat picture = cv::imread(png.string(), cv::IMREAD_COLOR);  // BGR
  ASSERT_FALSE(picture.empty());
  int red = 0, other = 0;
  for (int y = 0; y < picture.rows; ++y) {
    for (int x = 0; x < picture.cols; ++x) {
      const cv::Vec3b& p = picture.at<cv::Vec3b>(y, x);
      if (p[2] > 200 && p[1] < 40 && p[0] < 40 && x < 40 && y < 40) {
        ++red;
      } else if (p[0] + p[1] + p[2] > 0) {
        ++other;
      }
    }
  }
  EXPECT_GT(red, 20);
  EXPECT_EQ(other, 0);
}

// A small marker far away and tilted in a noisy image: its two planar poses fit alike,
// and the daemon draws them as unsure rather than as certain.
TEST_F(Cli, AnAmbiguousPoseIsDrawnAsLowConfidence) {
  const fs::path config =
      write("ostd.toml", test_config("[camera]\nfps = 240.0\n[sim]\npath = \"static\"\n"
                                     "distance_mm = 1200.0\ncenter_mm = [0.0, 0.0]\n"
                                     "tilt_deg = [5.0, 2.5, 0.0]\nnoise_sigma = 6.0\n"));
  // The first frames of a small marker far away cannot tell the planar ambiguity's two
  // poses apart (later ones add up their evidence and settle it: test_tracking).
  const ProcessResult r = run_ostd({"run", "--config", config.string(), "--frames", "2"});
  ASSERT_EQ(r.status, 0) << r.err;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(
      r.err, m, std::regex("tracked ([0-9]+) \\([0-9.]+ %, low confidence ([0-9]+)")))
      << r.err;
  EXPECT_EQ(std::stoi(m[1]), 2) << r.err;
  EXPECT_EQ(std::stoi(m[2]), 2) << r.err;
}

TEST_F(Cli, MissingConfigNamesTheFile) {
  const ProcessResult r = run_ostd({"run", "--config", (dir_ / "nowhere.toml").string()});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find((dir_ / "nowhere.toml").string()), std::string::npos) << r.err;
}

TEST_F(Cli, CorruptConfigNamesFileAndLine) {
  const fs::path config = write("ostd.toml", test_config("[camera\nwidth = 640\n"));
  const ProcessResult r = run_ostd({"run", "--config", config.string(), "--frames", "1"});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find(config.string() + ":3:"), std::string::npos) << r.err;
}

TEST_F(Cli, MissingCameraDeviceIsAClearError) {
  // One attempt: the daemon gives up at once instead of waiting for the device to appear.
  const fs::path config = write("ostd.toml", test_config("[recovery]\nattempts = 1\n"));
  const ProcessResult r = run_ostd(
      {"run", "--config", config.string(), "--input", "v4l2:/dev/video99", "--frames", "1"});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("/dev/video99"), std::string::npos) << r.err;
}

TEST_F(Cli, UnreadableCaseMeshNamesTheMesh) {
  write("jaw.ply", "ply\nformat ascii 1.0\nthis is not a mesh\n");
  const fs::path case_file =
      write("case.toml", "name = \"broken\"\n[[object]]\nname = \"jaw\"\nmesh = \"jaw.ply\"\n");
  const fs::path config =
      write("ostd.toml", "calibration = \"" +
                             (source_config_dir() / "calibration/paper-device.yaml").string() +
                             "\"\ncase = \"" + case_file.string() + "\"\n");
  const ProcessResult r = run_ostd({"run", "--config", config.string(), "--frames", "1"});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find((dir_ / "jaw.ply").string()), std::string::npos) << r.err;
}

TEST_F(Cli, UndecodableImageInAnImagesFolderNamesTheFile) {
  const fs::path images = dir_ / "frames";
  fs::create_directories(images);
  write_file(images / "notes.txt", "not an image, and not named like one: skipped");
  write_file(images / "000.png", "this is not a PNG");
  const fs::path config = write("ostd.toml", test_config());
  const ProcessResult r = run_ostd(
      {"track", "--config", config.string(), "--input", "images:" + images.string(), "--json"});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find((images / "000.png").string()), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("notes.txt"), std::string::npos) << r.err;
}

// A photograph of another size than the calibration's would give a confident pose at the
// wrong distance (a 1280×960 frame with the 640×480 calibration: half the distance). It
// is refused, by source and both sizes, and the next frame of the right size is tracked.
TEST_F(Cli, AFrameOfAnotherSizeThanTheCalibrationsIsRefused) {
  const fs::path images = dir_ / "frames";
  fs::create_directories(images);
  cv::Mat big(960, 1280, CV_8UC1, cv::Scalar(200));
  ASSERT_TRUE(cv::imwrite((images / "000.png").string(), big));
  cv::Mat right(480, 640, CV_8UC1, cv::Scalar(200));
  ASSERT_TRUE(cv::imwrite((images / "001.png").string(), right));
  const fs::path config = write("ostd.toml", test_config());
  const ProcessResult r = run_ostd(
      {"track", "--config", config.string(), "--input", "images:" + images.string(), "--json"});
  ASSERT_EQ(r.status, 0) << r.err;
  std::istringstream lines(r.out);
  std::string first, second;
  ASSERT_TRUE(std::getline(lines, first));
  ASSERT_TRUE(std::getline(lines, second));
  const nlohmann::json refused = nlohmann::json::parse(first);
  EXPECT_FALSE(refused["detected"].get<bool>());
  const std::string why = refused["refused"].get<std::string>();
  EXPECT_NE(why.find("images:" + images.string()), std::string::npos) << why;
  EXPECT_NE(why.find("1280x960"), std::string::npos) << why;
  EXPECT_NE(why.find("640x480"), std::string::npos) << why;
  const nlohmann::json tracked = nlohmann::json::parse(second);
  EXPECT_FALSE(tracked.contains("refused")) << second;
}

}  // namespace
}  // namespace ostd::test
