// A case with a scan ([volume]) end to end: the example jaw's CT (written as a DICOM series
// by tests/generators/make_example_ct, which shares no code with ostd's reader) placed by
// its fiducial beads in the case file, drawn by `ostd render` and by `ostd run`. The canal
// in the scan must land where the canal mesh lands for the same pose, and every mistake in
// the [volume] table is refused by check-config with the case file named.
#include <gtest/gtest.h>

#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

#include <toml++/toml.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "tests/e2e/ostd_process.hpp"

namespace ostd::test {
namespace {

namespace fs = std::filesystem;

struct Bead {
  std::array<double, 3> scan_mm, case_mm;
};

class ScanCase : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(make_temp_dir("scan-case"));
    const std::string command = std::string("'") + OSTD_MAKE_EXAMPLE_CT + "' '" +
                                (source_config_dir() / "cases/example").string() + "' '" +
                                (*dir_ / "ct").string() + "' > /dev/null";
    ASSERT_EQ(std::system(command.c_str()), 0) << command;
    const toml::table geometry = toml::parse_file((*dir_ / "ct/geometry.toml").string());
    beads_ = new std::vector<Bead>;
    for (const toml::node& bead : *geometry["bead"].as_array()) {
      Bead b{};
      for (int i = 0; i < 3; ++i) {
        b.scan_mm[i] = (*bead.as_table())["scan_mm"][i].value_or(0.0);
        b.case_mm[i] = (*bead.as_table())["case_mm"][i].value_or(0.0);
      }
      beads_->push_back(b);
    }
    // A calibration of scale factor 1, so that the jaw is drawn large enough to compare.
    std::string calibration = read_file(source_config_dir() / "calibration/paper-device.yaml");
    calibration.replace(calibration.find("scale_factor: 4.71428"), 21, "scale_factor: 1.0");
    write_file(*dir_ / "calibration.yaml", calibration);
    // The marker faces the camera 330 mm away, the jaw below it in view.
    write_file(*dir_ / "pose.json",
               "{\"T_cam_marker\": [1, 0, 0, 0,  0, -1, 0, -110,  0, 0, -1, 330,  0, 0, 0, 1]}");
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
    delete beads_;
  }

  // The canal mesh alone, drawn yellow and flat.
  static std::string canal_mesh_case() {
    return "name = \"canal mesh\"\n[[object]]\nname = \"nerve_canal\"\nmesh = \"" +
           (source_config_dir() / "cases/example/nerve_canal.ply").string() +
           "\"\ncolor = [1.0, 0.85, 0.0, 1.0]\nposition_mm = [0.0, -50.0, 0.0]\n";
  }
  // The scan alone, placed by its beads as a person picks them: each a little off.
  static std::string scan_case(const std::string& extra = "") {
    std::ostringstream c;
    c << "name = \"canal in the CT\"\n[volume]\npath = \"ct\"\ntransfer = \"canal\"\n"
      << "roi_min_mm = [-40, -80, -5]\nroi_max_mm = [40, -20, 35]\n"
      << extra;
    const double off[4][3] = {
        {0.1, -0.1, 0.05}, {-0.05, 0.1, 0.1}, {0.1, 0.05, -0.1}, {-0.1, -0.05, 0.05}};
    for (std::size_t i = 0; i < beads_->size(); ++i) {
      const Bead& b = (*beads_)[i];
      c << "[[volume.fiducial]]\nscan_mm = [" << b.scan_mm[0] + off[i % 4][0] << ", "
        << b.scan_mm[1] + off[i % 4][1] << ", " << b.scan_mm[2] + off[i % 4][2] << "]\n"
        << "case_mm = [" << b.case_mm[0] << ", " << b.case_mm[1] << ", " << b.case_mm[2] << "]\n";
    }
    return c.str();
  }
  static fs::path config_for(const std::string& name, const std::string& case_text) {
    write_file(*dir_ / (name + ".case.toml"), case_text);
    fs::path config = *dir_ / (name + ".toml");
    write_file(config, "calibration = \"" + (*dir_ / "calibration.yaml").string() +
                           "\"\ncase = \"" + (*dir_ / (name + ".case.toml")).string() + "\"\n");
    return config;
  }
  static cv::Mat render(const fs::path& config, const std::string& name) {
    const fs::path out = *dir_ / (name + ".png");
    const ProcessResult r = run_ostd({"render", "--config", config.string(), "--pose",
                                      (*dir_ / "pose.json").string(), "--out", out.string()});
    EXPECT_EQ(r.status, 0) << r.err;
    return cv::imread(out.string(), cv::IMREAD_COLOR);
  }

  static fs::path* dir_;
  static std::vector<Bead>* beads_;
};
fs::path* ScanCase::dir_ = nullptr;
std::vector<Bead>* ScanCase::beads_ = nullptr;

// Yellow: red and green high, blue low (BGR).
cv::Mat yellow(const cv::Mat& bgr) {
  cv::Mat mask(bgr.size(), CV_8U, cv::Scalar(0));
  for (int r = 0; r < bgr.rows; ++r) {
    for (int c = 0; c < bgr.cols; ++c) {
      const cv::Vec3b& p = bgr.at<cv::Vec3b>(r, c);
      mask.at<uint8_t>(r, c) = (p[2] > 90 && p[1] > 70 && p[0] < 0.45 * p[2]) ? 255 : 0;
    }
  }
  return mask;
}

cv::Point2d centroid(const cv::Mat& mask) {
  const cv::Moments m = cv::moments(mask, true);
  return {m.m10 / m.m00, m.m01 / m.m00};
}

TEST_F(ScanCase, TheCanalInTheScanIsDrawnWhereTheCanalMeshIs) {
  const cv::Mat mesh = render(config_for("mesh", canal_mesh_case()), "mesh");
  const cv::Mat scan = render(config_for("scan", scan_case()), "scan");
  ASSERT_FALSE(mesh.empty());
  ASSERT_FALSE(scan.empty());
  const cv::Mat a = yellow(mesh), b = yellow(scan);
  const int mesh_px = cv::countNonZero(a), scan_px = cv::countNonZero(b);
  ASSERT_GT(mesh_px, 100) << "the canal mesh is not in view";
  EXPECT_GT(scan_px, mesh_px / 3) << "the scan's canal is missing or faint";
  const cv::Point2d d = centroid(a) - centroid(b);
  EXPECT_LT(std::hypot(d.x, d.y), 1.5) << "mesh " << centroid(a) << ", scan " << centroid(b);
  cv::Mat both, either;
  cv::bitwise_and(a, b, both);
  cv::bitwise_or(a, b, either);
  EXPECT_GT(static_cast<double>(cv::countNonZero(both)) / cv::countNonZero(either), 0.5);
}

TEST_F(ScanCase, ACutAwayHalfIsNotDrawn) {
  const cv::Mat whole = render(config_for("whole", scan_case()), "whole");
  // Everything behind y = -45 mm of the case frame (toward the ramus) is cut away.
  const cv::Mat cut = render(config_for("cut", scan_case("clip_plane = [0, 1, 0, 45]\n")), "cut");
  const cv::Mat a = yellow(whole), b = yellow(cut);
  ASSERT_GT(cv::countNonZero(a), 100);
  EXPECT_LT(cv::countNonZero(b), cv::countNonZero(a) * 0.8);
  EXPECT_GT(cv::countNonZero(b), 0) << "the canal's front part stays";
}

// The presets check-config accepts are the renderer's: each draws something.
TEST_F(ScanCase, EveryTransferPresetTheCaseTakesIsDrawn) {
  for (const std::string preset : {"bone", "soft-tissue", "canal"}) {
    std::string text = scan_case();
    text.replace(text.find("transfer = \"canal\""), 18, "transfer = \"" + preset + "\"");
    const cv::Mat picture = render(config_for("preset-" + preset, text), "preset-" + preset);
    ASSERT_FALSE(picture.empty()) << preset;
    cv::Mat gray;
    cv::cvtColor(picture, gray, cv::COLOR_BGR2GRAY);
    EXPECT_GT(cv::countNonZero(gray), 100) << preset;
  }
}

// A transfer function of the case's own: the canal's band of values in green.
TEST_F(ScanCase, TheCasesOwnTransferFunctionIsUsed) {
  std::string text = scan_case();
  text.replace(text.find("transfer = \"canal\""), 18,
               "transfer_points = [[-100, 0, 1, 0, 0], [-20, 0, 1, 0, 0.9], [120, 0, 1, 0, 0.9], "
               "[220, 0, 1, 0, 0]]\nmax_gradient_per_mm = 800");
  const cv::Mat own = render(config_for("own-transfer", text), "own-transfer");
  const cv::Mat mesh = render(config_for("mesh-for-own", canal_mesh_case()), "mesh-for-own");
  ASSERT_FALSE(own.empty());
  cv::Mat green(own.size(), CV_8U, cv::Scalar(0));
  for (int r = 0; r < own.rows; ++r) {
    for (int c = 0; c < own.cols; ++c) {
      const cv::Vec3b& p = own.at<cv::Vec3b>(r, c);
      green.at<uint8_t>(r, c) = (p[1] > 70 && p[2] < 0.45 * p[1] && p[0] < 0.45 * p[1]) ? 255 : 0;
    }
  }
  const cv::Mat canal = yellow(mesh);
  ASSERT_GT(cv::countNonZero(green), cv::countNonZero(canal) / 3) << "no green canal";
  const cv::Point2d d = centroid(green) - centroid(canal);
  EXPECT_LT(std::hypot(d.x, d.y), 1.5);
  EXPECT_EQ(cv::countNonZero(yellow(own)), 0) << "the canal preset's yellow was used";
}

TEST_F(ScanCase, RunLogsWhatWasLoadedAndItsCost) {
  const fs::path config = config_for("run", scan_case());
  std::string text = read_file(config);
  write_file(config, text + "[run]\nframes = 3\n");
  const ProcessResult r = run_ostd({"run", "--config", config.string()});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("ostd: scan " + (*dir_ / "ct").string() + " (CT, "), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find(" placed by 4 fiducials (FRE "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(" MiB of texture), transfer canal"), std::string::npos) << r.err;
}

TEST_F(ScanCase, MistakesAreRefusedByCheckConfigWithTheCaseNamed) {
  // A fiducial picked 5 mm off: the fit is refused, not drawn 5 mm wrong.
  std::string off = scan_case();
  const std::string first = "scan_mm = [";
  std::ostringstream shifted;
  const Bead& b = beads_->front();
  shifted << first << b.scan_mm[0] + 5.0 << ", " << b.scan_mm[1] << ", " << b.scan_mm[2] << "]";
  const std::size_t line_end = off.find('\n', off.find(first));
  off.replace(off.find(first), line_end - off.find(first), shifted.str());
  ProcessResult r = run_ostd({"check-config", config_for("off", off).string()});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("off.case.toml: volume: "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("registration error"), std::string::npos) << r.out;

  // A region of interest beside the scan.
  std::string beside = scan_case();
  beside.replace(beside.find("roi_min_mm = [-40, -80, -5]"), 27, "roi_min_mm = [900, 900, 900]");
  beside.replace(beside.find("roi_max_mm = [40, -20, 35]"), 26, "roi_max_mm = [950, 950, 950]");
  r = run_ostd({"check-config", config_for("beside", beside).string()});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("volume.roi_min_mm/roi_max_mm: "), std::string::npos) << r.out;

  // Not a scan at all.
  fs::create_directories(*dir_ / "notes");
  write_file(*dir_ / "notes" / "readme.txt", "no DICOM here\n");
  std::string notes = scan_case();
  notes.replace(notes.find("path = \"ct\""), 11, "path = \"notes\"");
  r = run_ostd({"check-config", config_for("notes", notes).string()});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find((*dir_ / "notes").string()), std::string::npos) << r.out;
}

}  // namespace
}  // namespace ostd::test
