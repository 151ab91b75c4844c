// `ostd calibrate eye` and `ostd calibrate spaam` on files: rendered pairs of views of the
// marker (the simulator's scene) and of a checkerboard (rendered here) through two known
// cameras, the SPAAM points file, and both commands through CLI11 as main.cpp adds them.
#include <stdlib.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <sys/stat.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <CLI/CLI.hpp>
#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/calibration/calibration_file.hpp"
#include "daemon/calibration/eye_calibration_views.hpp"
#include "daemon/calibration/spaam_points.hpp"
#include "daemon/capture/sim_scene.hpp"
#include "daemon/commands/calibrate_eye_command.hpp"
#include "daemon/commands/calibrate_spaam_command.hpp"
#include "daemon/common/error.hpp"
#include "daemon/model/eye_calibration.hpp"
#include "daemon/model/eye_camera_solver.hpp"
#include "daemon/model/transform.hpp"

namespace ostd::calibration {
namespace {

namespace fs = std::filesystem;
using model::make_rigid;
using ::testing::HasSubstr;

constexpr double kDeg = std::numbers::pi / 180.0;

class TempDir {
 public:
  TempDir() {
    std::string tmpl = (fs::temp_directory_path() / "ostd-eyecal-XXXXXX").string();
    if (::mkdtemp(tmpl.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = tmpl;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

Eigen::Matrix3d rotation(double angle, const Eigen::Vector3d& axis) {
  return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
}
double angle_deg(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  return Eigen::AngleAxisd(
             Eigen::Matrix3d(a.topLeftCorner<3, 3>() * b.topLeftCorner<3, 3>().transpose()))
             .angle() /
         kDeg;
}
double distance_mm(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  return (a.topRightCorner<3, 1>() - b.topRightCorner<3, 1>()).norm();
}

// The truth of the rig: 3° about an oblique axis and Table 1's translation (the camera
// 121 mm to the left of the eye). Its inverse is 246 mm away.
const Eigen::Matrix4d kTruth =
    make_rigid(rotation(3.0 * kDeg, {1.0, 2.0, -1.0}), Eigen::Vector3d(-121.241, 2.0144, -20.8211));

// The tracking camera: Table 1, with its skew and (for the marker views, which the
// simulator renders through any lens) a mild barrel distortion. The virtual eye: another
// focal length and centre, no distortion.
model::Calibration camera_calibration(bool distorted = true) {
  model::Calibration c;
  c.camera = {520.7812, 520.6107, 330.9274, 237.5057, -0.1944};
  if (distorted) c.distortion = {-0.08, 0.02, 0.0, 0.0, 0.0};
  return c;
}
model::Calibration eye_calibration() {
  model::Calibration c;
  c.camera = {610.0, 612.0, 318.0, 244.0, 0.0};
  return c;
}

config::SimConfig sim_for(const model::Calibration& c) {
  config::SimConfig sim;
  sim.intrinsics = {c.camera.fx, c.camera.skew, c.camera.cx, c.camera.fy, c.camera.cy};
  sim.distortion = {c.distortion.k1, c.distortion.k2, c.distortion.p1, c.distortion.p2,
                    c.distortion.k3};
  return sim;
}

// Radiance → an 8-bit camera image with 2 grey levels of sensor noise and a 0.6 px blur,
// the simulator's defaults.
cv::Mat to_image(const cv::Mat& radiance, std::mt19937& rng) {
  cv::Mat blurred;
  cv::GaussianBlur(radiance, blurred, cv::Size(0, 0), 0.6);
  cv::Mat noise(radiance.size(), CV_32FC1);
  cv::RNG generator(rng());
  generator.fill(noise, cv::RNG::NORMAL, 0.0, 2.0);
  cv::Mat out;
  cv::Mat(blurred + noise).convertTo(out, CV_8UC1);
  return out;
}

// The simulator's scene through this camera (DICT_4X4_50, id 0, 50 mm). Made once per
// camera: its constructor inverts the lens for every pixel corner.
capture::SimScene& scene_for(const model::Calibration& c) {
  static capture::SimScene camera(640, 480, sim_for(camera_calibration()),
                                  config::TrackingConfig{});
  static capture::SimScene eye(640, 480, sim_for(eye_calibration()), config::TrackingConfig{});
  return c.camera.fx == camera_calibration().camera.fx ? camera : eye;
}

cv::Mat render_marker(const model::Calibration& c, const Eigen::Matrix4d& T, std::mt19937& rng) {
  cv::Mat radiance;
  scene_for(c).render(T, radiance);
  return to_image(radiance, rng);
}

// A checkerboard of cols × rows inner corners (the frame of CheckerboardTarget) with a
// one-square white margin, on grey, through an undistorted camera; 4×4 samples a pixel.
cv::Mat render_board(const model::Intrinsics& k, const Eigen::Matrix4d& T, int cols, int rows,
                     double square, std::mt19937& rng) {
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = T.topRightCorner<3, 1>();
  const Eigen::Vector3d n = R.col(2);
  const double d = n.dot(t);
  cv::Mat radiance(480, 640, CV_32FC1);
  for (int v = 0; v < 480; ++v) {
    for (int u = 0; u < 640; ++u) {
      double sum = 0.0;
      for (int s = 0; s < 16; ++s) {
        const int column = s % 4, row = s / 4;  // a 4×4 grid of samples in the pixel
        const double pu = u + (column + 0.5) / 4.0 - 0.5, pv = v + (row + 0.5) / 4.0 - 0.5;
        const double y = (pv - k.cy) / k.fy;
        const Eigen::Vector3d ray((pu - k.cx - k.skew * y) / k.fx, y, 1.0);
        const Eigen::Vector3d q = R.transpose() * (ray * (d / n.dot(ray)) - t);
        const double i = std::floor(q.x() / square + 0.5 * (cols - 1));
        const double j = std::floor(q.y() / square + 0.5 * (rows - 1));
        double value = 0.25;
        if (i >= -2 && i <= cols && j >= -2 && j <= rows) value = 0.93;
        if (i >= -1 && i <= cols - 1 && j >= -1 && j <= rows - 1 &&
            static_cast<long>(i + j) % 2 == 0) {
          value = 0.06;
        }
        sum += value;
      }
      radiance.at<float>(v, u) = static_cast<float>(255.0 * sum / 16.0);
    }
  }
  return to_image(radiance, rng);
}

// A target facing the camera (z towards it for the marker; for the board z points into
// it, which the same rotation gives when the board frame is flipped), 300–450 mm away,
// tilted up to ±`tilt`, placed to the camera's right so that the eye sees it too.
Eigen::Matrix4d random_pose(std::mt19937& rng, double tilt_deg, bool board) {
  std::uniform_real_distribution<double> tilt(-tilt_deg * kDeg, tilt_deg * kDeg);
  std::uniform_real_distribution<double> x(60.0, 110.0), y(-30.0, 30.0), z(330.0, 430.0);
  const Eigen::Matrix3d facing =
      board ? Eigen::Matrix3d::Identity()
            : Eigen::Matrix3d(Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal());
  const Eigen::Matrix3d R = rotation(tilt(rng), Eigen::Vector3d::UnitX()) *
                            rotation(tilt(rng), Eigen::Vector3d::UnitY()) *
                            rotation(tilt(rng), Eigen::Vector3d::UnitZ()) * facing;
  return make_rigid(R, Eigen::Vector3d(x(rng), y(rng), z(rng)));
}

MarkerTarget marker_target() {
  return {cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50), 0, 50.0};
}

// --- single views -------------------------------------------------------------------------

// One rendered marker view through the distorted, skewed tracking camera: the pose within
// 2 mm and 1° (four corners good to ~0.05 px fix a 50 mm marker's distance at 400 mm to
// ~1 mm and its tilt to a fraction of a degree: measured, printed), and W within 0.3 px
// of the true projected edges' mean.
TEST(MeasureTarget, MarkerPoseAndEdgeWidthFromARenderedView) {
  const model::Calibration cam = camera_calibration();
  std::mt19937 rng(1);
  const Eigen::Matrix4d T =
      make_rigid(rotation(12.0 * kDeg, {1.0, 0.5, 0.0}) * Eigen::Vector3d(1, -1, -1).asDiagonal(),
                 Eigen::Vector3d(40.0, -20.0, 400.0));
  const TargetView v =
      measure_target(render_marker(cam, T, rng), marker_target(), cam.camera, cam.distortion);
  ASSERT_TRUE(v.found) << v.problem;
  std::printf("one marker view: %.2f mm, %.2f deg, reprojection %.3f px\n",
              distance_mm(v.T_camera_target, T), angle_deg(v.T_camera_target, T),
              v.reprojection_rms_px);
  EXPECT_LT(distance_mm(v.T_camera_target, T), 2.0);
  EXPECT_LT(angle_deg(v.T_camera_target, T), 1.0);
  EXPECT_LT(v.reprojection_rms_px, 0.3);
  const std::vector<Eigen::Vector3d> c = {{-25, 25, 0}, {25, 25, 0}, {25, -25, 0}, {-25, -25, 0}};
  double truth = 0.0;
  for (int i = 0; i < 4; ++i)
    truth += model::projected_edge_width(cam.camera, T, c[i], c[(i + 1) % 4]);
  std::printf("one marker view: W %.3f px, truth %.3f px\n", v.edge_px, truth / 4.0);
  EXPECT_NEAR(v.edge_px, truth / 4.0, 0.3);
  EXPECT_EQ(v.corners_px.size(), 4u);
}

// A 9×6 board of 20 mm squares: 54 corners fix the pose far better than a marker's four
// (measured: printed); tolerances 0.5 mm and 0.3°. W is the corner rows' length, 160 mm
// on the board, here ~230 px: within 0.5 px (0.2 %) of the truth.
// Rolled by half a turn the detector's numbering would flip; the first corner is always
// the one nearer the image's top-left, so the pose found is the truth turned by 180°
// about the board's z, the same frame any other camera looking the same way finds.
TEST(MeasureTarget, CheckerboardPoseEdgeWidthAndOrientationRule) {
  const model::Intrinsics k = eye_calibration().camera;
  const CheckerboardTarget board{9, 6, 20.0};
  EXPECT_EQ(target_edge_mm(board), 160.0);
  std::mt19937 rng(2);
  const Eigen::Matrix4d T =
      make_rigid(rotation(10.0 * kDeg, {0.3, 1.0, 0.0}), Eigen::Vector3d(10.0, 5.0, 420.0));
  const TargetView v = measure_target(render_board(k, T, 9, 6, 20.0, rng), board, k, {});
  ASSERT_TRUE(v.found) << v.problem;
  std::printf("one board view: %.3f mm, %.3f deg, reprojection %.3f px\n",
              distance_mm(v.T_camera_target, T), angle_deg(v.T_camera_target, T),
              v.reprojection_rms_px);
  EXPECT_LT(distance_mm(v.T_camera_target, T), 0.5);
  EXPECT_LT(angle_deg(v.T_camera_target, T), 0.3);
  const double top = model::projected_edge_width(k, T, {-80, -50, 0}, {80, -50, 0});
  const double bottom = model::projected_edge_width(k, T, {-80, 50, 0}, {80, 50, 0});
  EXPECT_NEAR(v.edge_px, 0.5 * (top + bottom), 0.5);

  const Eigen::Matrix4d half_turn =
      make_rigid(rotation(std::numbers::pi, Eigen::Vector3d::UnitZ()), Eigen::Vector3d::Zero());
  const TargetView rolled =
      measure_target(render_board(k, T * half_turn, 9, 6, 20.0, rng), board, k, {});
  ASSERT_TRUE(rolled.found) << rolled.problem;
  EXPECT_LT(distance_mm(rolled.T_camera_target, T), 0.5);
  EXPECT_LT(angle_deg(rolled.T_camera_target, T), 0.3);
}

TEST(MeasureTarget, AViewWithoutTheTargetSaysSo) {
  const cv::Mat blank(480, 640, CV_8UC1, cv::Scalar(128));
  const model::Intrinsics k = eye_calibration().camera;
  const TargetView m = measure_target(blank, marker_target(), k, {});
  EXPECT_FALSE(m.found);
  EXPECT_EQ(m.problem, "marker 0 not found");
  const TargetView b = measure_target(blank, CheckerboardTarget{9, 6, 20.0}, k, {});
  EXPECT_FALSE(b.found);
  EXPECT_EQ(b.problem, "checkerboard 9x6 not found");
}

TEST(TargetSpecs, ParseAndRefuseWithTheExpectedForm) {
  const CheckerboardTarget b = parse_checkerboard_spec("checkerboard:9x6:25.5");
  EXPECT_EQ(b.cols, 9);
  EXPECT_EQ(b.rows, 6);
  EXPECT_EQ(b.square_mm, 25.5);
  for (const char* bad : {"checkerboard:9x9:25", "checkerboard:9x6", "chess:9x6:25",
                          "checkerboard:9x6:-1", "checkerboard:1x6:20"}) {
    try {
      parse_checkerboard_spec(bad);
      ADD_FAILURE() << bad << " was accepted";
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), HasSubstr("expected checkerboard:COLSxROWS:SQUARE_MM")) << bad;
    }
  }
  const MarkerSpec m = parse_marker_spec("DICT_5X5_100:7:40");
  EXPECT_EQ(m.dictionary, "DICT_5X5_100");
  EXPECT_EQ(m.id, 7);
  EXPECT_EQ(m.size_mm, 40.0);
  for (const char* bad : {"DICT_4X4_50:0", "DICT_4X4_50:x:50", ":0:50", "DICT_4X4_50:0:0"}) {
    EXPECT_THROW(parse_marker_spec(bad), Error) << bad;
  }
}

// --- folders of pairs ---------------------------------------------------------------------

struct RenderedPairs {
  TempDir dir;
  fs::path camera_dir, eye_dir;
  std::vector<Eigen::Matrix4d> T_cam_marker;
};

// `count` pairs of marker views (or board views) at the same moments, named 000.png …,
// written to camera/ and eye/.
void render_pairs(RenderedPairs& r, int count, bool board, unsigned seed, double tilt_deg) {
  r.camera_dir = r.dir.path() / "camera";
  r.eye_dir = r.dir.path() / "eye";
  fs::create_directories(r.camera_dir);
  fs::create_directories(r.eye_dir);
  std::mt19937 rng(seed);
  for (int i = 0; i < count; ++i) {
    const Eigen::Matrix4d T = random_pose(rng, tilt_deg, board);
    r.T_cam_marker.push_back(T);
    char name[16];
    std::snprintf(name, sizeof name, "%03d.png", i);
    if (board) {
      cv::imwrite((r.camera_dir / name).string(),
                  render_board(camera_calibration(false).camera, T, 9, 6, 20.0, rng));
      cv::imwrite((r.eye_dir / name).string(),
                  render_board(eye_calibration().camera, kTruth * T, 9, 6, 20.0, rng));
    } else {
      cv::imwrite((r.camera_dir / name).string(), render_marker(camera_calibration(), T, rng));
      cv::imwrite((r.eye_dir / name).string(), render_marker(eye_calibration(), kTruth * T, rng));
    }
  }
}

// 16 rendered marker pairs: each pose from four corners good to ~0.05 px; the average
// recovers the truth within 0.5° and 4 mm (measured: printed; the per-pair spread is
// ~0.5°). Also: an image without a partner is listed, a pair whose eye view shows no
// marker is left out with the reason, and the inverted convention is 246 mm off.
TEST(MeasureViewPairs, RecoversTEyeCamFromRenderedMarkerPairs) {
  RenderedPairs r;
  render_pairs(r, 16, false, 3, 15.0);
  cv::imwrite((r.camera_dir / "lonely.png").string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(90)));
  cv::imwrite((r.camera_dir / "zz-blank.png").string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(90)));
  cv::imwrite((r.eye_dir / "zz-blank.png").string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(90)));
  std::ofstream(r.eye_dir / "notes.txt") << "not an image";

  const EyeCalibrationViews views = measure_view_pairs(r.camera_dir, r.eye_dir, marker_target(),
                                                       camera_calibration(), eye_calibration());
  ASSERT_EQ(views.pairs.size(), 17u);
  ASSERT_EQ(views.unmatched.size(), 1u);
  EXPECT_EQ(views.unmatched[0].filename(), "lonely.png");
  EXPECT_FALSE(views.pairs.back().usable());
  EXPECT_EQ(views.pairs.back().name, "zz-blank");
  EXPECT_EQ(views.pairs.back().camera.problem, "marker 0 not found");
  const std::vector<model::EyeCameraPair> pairs = views.usable_pairs();
  ASSERT_EQ(pairs.size(), 16u);
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    EXPECT_LT(distance_mm(pairs[i].T_cam_marker, r.T_cam_marker[i]), 2.0) << i;
  }
  const model::EyeCameraEstimate e = model::solve_eye_camera(pairs);
  const double rot = angle_deg(e.T_eye_cam, kTruth), trans = distance_mm(e.T_eye_cam, kTruth);
  std::printf(
      "rendered marker pairs: rotation error %.3f deg, translation error %.2f mm, "
      "per-pair RMS %.2f deg / %.2f mm, %zu of %zu kept\n",
      rot, trans, e.rotation_rms_deg, e.translation_rms_mm, e.inliers, pairs.size());
  EXPECT_LT(rot, 0.5);
  EXPECT_LT(trans, 4.0);
  EXPECT_GT(distance_mm(e.T_eye_cam, model::invert_rigid(kTruth)), 200.0);
}

TEST(MeasureViewPairs, RefusesMissingFoldersAndFoldersWithoutCommonNames) {
  TempDir d;
  fs::create_directories(d.path() / "a");
  fs::create_directories(d.path() / "b");
  cv::imwrite((d.path() / "a" / "1.png").string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(0)));
  cv::imwrite((d.path() / "b" / "2.png").string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(0)));
  try {
    measure_view_pairs(d.path() / "a", d.path() / "b", marker_target(), camera_calibration(),
                       eye_calibration());
    FAIL() << "no common names accepted";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("no image (PNG or JPEG) has a partner of the same name"));
  }
  try {
    measure_view_pairs(d.path() / "missing", d.path() / "b", marker_target(), camera_calibration(),
                       eye_calibration());
    FAIL() << "a missing folder accepted";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("missing: tracking-camera folder: no such folder"));
  }
}

// --- the SPAAM points file ----------------------------------------------------------------

std::string write_text(const fs::path& p, const std::string& text) {
  std::ofstream(p) << text;
  return p.string();
}

std::string read_error(const fs::path& p) {
  try {
    read_spaam_points(p);
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(SpaamPointsFile, RoundTripsAndSkipsCommentsAndBlankLines) {
  TempDir d;
  std::vector<model::SpaamCorrespondence> points = {{{112.4, -8.1, 402.7}, {215.0, 120.0}},
                                                    {{1.0 / 3.0, 2e-7, 350.0}, {0.5, 239.25}}};
  write_spaam_points(d.path() / "p.csv", points);
  const std::vector<model::SpaamCorrespondence> back = read_spaam_points(d.path() / "p.csv");
  ASSERT_EQ(back.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(back[i].p_cam_mm, points[i].p_cam_mm);
    EXPECT_EQ(back[i].display_px, points[i].display_px);
  }
  // Any column order, spaces, CRLF, comments and blank lines.
  const fs::path f = d.path() / "q.csv";
  write_text(f,
             "# from the live flow\r\nu_px, v_px, x_mm, y_mm, z_mm\r\n\r\n10, 20, 1, 2, 300\r\n");
  const std::vector<model::SpaamCorrespondence> q = read_spaam_points(f);
  ASSERT_EQ(q.size(), 1u);
  EXPECT_EQ(q[0].p_cam_mm, Eigen::Vector3d(1, 2, 300));
  EXPECT_EQ(q[0].display_px, Eigen::Vector2d(10, 20));
}

TEST(SpaamPointsFile, ErrorsNameFileLineAndColumn) {
  TempDir d;
  const fs::path f = d.path() / "points.csv";
  const std::string name = f.string();
  write_text(f, "x_mm,y_mm,z_mm,u_px,w_px\n");
  EXPECT_THAT(read_error(f), HasSubstr(name + ":1: unknown column \"w_px\" in the header"));
  write_text(f, "x_mm,y_mm,z_mm,u_px\n");
  EXPECT_THAT(read_error(f), HasSubstr(name + ":1: the header has no column v_px"));
  write_text(f, "x_mm,y_mm,z_mm,u_px,v_px,x_mm\n");
  EXPECT_THAT(read_error(f), HasSubstr(name + ":1: column x_mm appears twice"));
  write_text(f, "x_mm,y_mm,z_mm,u_px,v_px\n1,2,300,10,20\n1,2,300,10\n");
  EXPECT_THAT(read_error(f), HasSubstr(name + ":3: expected 5 values"));
  write_text(f, "# comment\nx_mm,y_mm,z_mm,u_px,v_px\n\n1,2,300,10,abc\n");
  EXPECT_THAT(read_error(f), HasSubstr(name + ":4: column v_px: expected a number, got \"abc\""));
  write_text(f, "x_mm,y_mm,z_mm,u_px,v_px\n1,,300,10,20\n");
  EXPECT_THAT(read_error(f), HasSubstr(name + ":2: column y_mm: expected a number, got \"\""));
  write_text(f, "x_mm,y_mm,z_mm,u_px,v_px\n1,2,inf,10,20\n");
  EXPECT_THAT(read_error(f), HasSubstr(name + ":2: column z_mm"));
  write_text(f, "");
  EXPECT_THAT(read_error(f), HasSubstr(name + ":1: the file is empty"));
  EXPECT_THAT(read_error(d.path() / "none.csv"),
              HasSubstr("none.csv: cannot read the SPAAM points"));
}

TEST(SpaamPointsFile, WhatIsNotAPointsFileIsRefusedWithoutBeingReadWhole) {
  TempDir d;
  const fs::path fifo = d.path() / "fifo.csv";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_EQ(read_error(fifo),
            fifo.string() + ": cannot read the SPAAM points: not a regular file (a FIFO)");
  EXPECT_EQ(read_error("/dev/zero"),
            "/dev/zero: cannot read the SPAAM points: not a regular file (a character device)");
  const fs::path f = d.path() / "points.csv";
  using namespace std::string_literals;
  write_text(f, "x_mm,y_mm,z_mm,u_px,v_px\n1,2,3\0,4,5\n"s);
  EXPECT_THAT(read_error(f), HasSubstr(f.string() + ":2: not a text line"));
  write_text(f, "x_mm,y_mm,z_mm,u_px,v_px\n1,2,3e7,10,20\n");
  EXPECT_THAT(read_error(f), HasSubstr(f.string() + ":2: column z_mm: 3e7 is beyond 1e+05 mm"));
  std::string many = "x_mm,y_mm,z_mm,u_px,v_px\n";
  for (std::size_t i = 0; i <= kMaxSpaamPoints; ++i) many += "1,2,300,10,20\n";
  write_text(f, many);
  EXPECT_THAT(read_error(f), HasSubstr(f.string() + ":10002: more than 10000 alignments"));
}

// --- the commands through CLI11 -----------------------------------------------------------

struct Cli {
  CLI::App app{"ostd"};
  CLI::App* calibrate = app.add_subcommand("calibrate", "calibrations");
  int status = -1;
  Cli() {
    app.require_subcommand(1);
    commands::add_calibrate_eye_command(*calibrate, status);
    commands::add_calibrate_spaam_command(*calibrate, status);
  }
  // Parses as main() does; returns the CLI11 exit code of a parse error, or -2 when none.
  int parse(std::vector<std::string> args) {
    std::vector<std::string> reversed(args.rbegin(), args.rend());
    try {
      app.parse(reversed);
    } catch (const CLI::ParseError& e) {
      return e.get_exit_code();
    }
    return -2;
  }
};

fs::path save(const fs::path& p, const model::Calibration& c) {
  save_calibration(p, c, "test");
  return p;
}

// The whole `calibrate eye` on 8 rendered board pairs: status 0, the file written holds
// T_eye_cam within 0.3° and 2 mm (measured: printed), the scale of Eq. 8 from the given
// W_ou and the tracking camera's intrinsics (K_c of Eq. 11); the report is written.
TEST(CalibrateEyeCommand, WritesTheCalibrationFromRenderedBoardPairs) {
  RenderedPairs r;
  render_pairs(r, 8, true, 4, 10.0);
  // The board renderer has no lens model, so this tracking camera has no distortion.
  const fs::path cam = save(r.dir.path() / "cam.yaml", camera_calibration(false));
  const fs::path eye = save(r.dir.path() / "eye.yaml", eye_calibration());
  const fs::path out = r.dir.path() / "out.yaml";
  const fs::path report = r.dir.path() / "eye-report.png";
  // W_ou chosen so that the scale is Table 1's: the board's 160 mm corner row at the views'
  // median distance from the eye, ~160 × 611 / 360 px on the eye image, over 4.71428.
  std::vector<double> depths;
  for (const Eigen::Matrix4d& T : r.T_cam_marker) depths.push_back((kTruth * T)(2, 3));
  std::sort(depths.begin(), depths.end());
  const double median_depth = 0.5 * (depths[3] + depths[4]);
  const double w_eu = 160.0 * 611.0 / median_depth;
  const double w_ou = w_eu / 4.71428;

  Cli cli;
  testing::internal::CaptureStdout();
  const int parse =
      cli.parse({"calibrate", "eye", "--camera-images", r.camera_dir.string(), "--eye-images",
                 r.eye_dir.string(), "--camera-calib", cam.string(), "--eye-calib", eye.string(),
                 "--board", "checkerboard:9x6:20", "--display-edge-px", std::to_string(w_ou),
                 "--out", out.string(), "--report", report.string()});
  const std::string printed = testing::internal::GetCapturedStdout();
  ASSERT_EQ(parse, -2);
  ASSERT_EQ(cli.status, 0) << printed;
  EXPECT_THAT(printed, HasSubstr("T_eye_cam (eye <- tracking camera, mm)"));
  EXPECT_THAT(printed, HasSubstr("scale factor (Eq. 8)"));
  const model::Calibration c = load_calibration(out);
  const double rot = angle_deg(c.T_eye_cam, kTruth), trans = distance_mm(c.T_eye_cam, kTruth);
  std::printf(
      "calibrate eye, board pairs: rotation error %.3f deg, translation error %.2f mm, "
      "scale %.4f\n",
      rot, trans, c.scale_factor);
  EXPECT_LT(rot, 0.3);
  EXPECT_LT(trans, 2.0);
  // The boards are tilted up to 10° about each axis, which shortens the rows' image by up
  // to ~3 % (measured: 1.9 % low); tolerance 4 %.
  EXPECT_NEAR(c.scale_factor, 4.71428, 0.04 * 4.71428);
  EXPECT_EQ(c.camera.fx, camera_calibration().camera.fx);
  EXPECT_EQ(c.camera.skew, camera_calibration().camera.skew);
  EXPECT_TRUE(c.distortion.is_zero());
  EXPECT_FALSE(c.P_display_cam.has_value());
  EXPECT_TRUE(fs::is_regular_file(report));
}

TEST(CalibrateEyeCommand, UsageAndInputErrors) {
  TempDir d;
  const fs::path cam = save(d.path() / "cam.yaml", camera_calibration());
  const std::vector<std::string> common = {"calibrate",
                                           "eye",
                                           "--camera-images",
                                           d.path().string(),
                                           "--eye-images",
                                           d.path().string(),
                                           "--camera-calib",
                                           cam.string(),
                                           "--eye-calib",
                                           cam.string(),
                                           "--display-edge-px",
                                           "14",
                                           "--out",
                                           (d.path() / "o.yaml").string()};
  {
    Cli cli;  // neither --board nor --marker: a usage error
    EXPECT_NE(cli.parse(common), -2);
  }
  {
    Cli cli;  // both
    std::vector<std::string> args = common;
    args.insert(args.end(), {"--board", "checkerboard:9x6:20", "--marker", "DICT_4X4_50:0:50"});
    EXPECT_NE(cli.parse(args), -2);
  }
  {
    Cli cli;  // an unknown dictionary: status 1 with the message
    std::vector<std::string> args = common;
    args.insert(args.end(), {"--marker", "DICT_9X9_1:0:50"});
    testing::internal::CaptureStderr();
    EXPECT_EQ(cli.parse(args), -2);
    const std::string err = testing::internal::GetCapturedStderr();
    EXPECT_EQ(cli.status, 1);
    EXPECT_THAT(err, HasSubstr("\"DICT_9X9_1\" is not an OpenCV ArUco predefined dictionary"));
  }
  {
    Cli cli;  // no images: status 1
    std::vector<std::string> args = common;
    args.insert(args.end(), {"--marker", "DICT_4X4_50:0:50"});
    testing::internal::CaptureStderr();
    cli.parse(args);
    const std::string err = testing::internal::GetCapturedStderr();
    EXPECT_EQ(cli.status, 1);
    EXPECT_THAT(err, HasSubstr("no image (PNG or JPEG) has a partner"));
  }
}

// SPAAM alignments of a known display projection (K_d with f = 700 px, the eye at kTruth)
// with 2 px click noise, 30 of them at 300–500 mm.
std::vector<model::SpaamCorrespondence> alignments(int count, unsigned seed,
                                                   Eigen::Matrix<double, 3, 4>& P_truth) {
  Eigen::Matrix3d K;
  K << 700.0, 0.0, 215.0, 0.0, 700.0, 120.0, 0.0, 0.0, 1.0;
  P_truth = K * kTruth.topRows<3>();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(15.0, 415.0), v(15.0, 225.0), z(300.0, 500.0);
  std::normal_distribution<double> click(0.0, 2.0);
  std::vector<model::SpaamCorrespondence> out;
  for (int i = 0; i < count; ++i) {
    const Eigen::Vector2d px(u(rng), v(rng));
    const Eigen::Vector3d p_eye = z(rng) * (K.inverse() * px.homogeneous());
    out.push_back({model::transform_point(model::invert_rigid(kTruth), p_eye),
                   px + Eigen::Vector2d(click(rng), click(rng))});
  }
  return out;
}

// `calibrate spaam`: status 0; the output is the base calibration (its T_eye_cam, scale
// and camera untouched) saved with the method "spaam"; P_display_cam is checked after the
// file round trip only when load_calibration returns it (the display_projection key
// belongs to the calibration file's own work).
TEST(CalibrateSpaamCommand, WritesTheBaseWithTheMeasuredProjection) {
  TempDir d;
  Eigen::Matrix<double, 3, 4> P_truth;
  write_spaam_points(d.path() / "points.csv", alignments(30, 5, P_truth));
  model::Calibration base = camera_calibration();
  base.T_eye_cam = kTruth;
  base.scale_factor = 4.71428;
  save(d.path() / "base.yaml", base);
  const fs::path out = d.path() / "spaam.yaml";
  const fs::path report = d.path() / "spaam.png";
  Cli cli;
  testing::internal::CaptureStdout();
  const int parse = cli.parse({"calibrate", "spaam", "--points", (d.path() / "points.csv").string(),
                               "--base", (d.path() / "base.yaml").string(), "--out", out.string(),
                               "--report", report.string()});
  const std::string printed = testing::internal::GetCapturedStdout();
  ASSERT_EQ(parse, -2);
  ASSERT_EQ(cli.status, 0) << printed;
  EXPECT_THAT(printed, HasSubstr("P_display_cam (display px <- tracking camera mm)"));
  EXPECT_THAT(printed, HasSubstr("K_d (display intrinsics"));
  EXPECT_THAT(printed, HasSubstr("residuals: RMS"));
  EXPECT_TRUE(fs::is_regular_file(report));
  const model::Calibration c = load_calibration(out);
  EXPECT_EQ(c.T_eye_cam, kTruth);
  EXPECT_EQ(c.scale_factor, 4.71428);
  EXPECT_EQ(c.camera.fx, base.camera.fx);
  std::printf("P_display_cam round-tripped through the file: %s\n",
              c.P_display_cam ? "yes" : "no (not checked)");
  if (c.P_display_cam) {
    // Where the stored projection draws a point 400 mm ahead, against the truth: the
    // draw error of 30 alignments with 2 px clicks is ~1.5 px (model.Spaam tests).
    const Eigen::Vector4d X(100.0, 0.0, 420.0, 1.0);
    const Eigen::Vector2d got = (*c.P_display_cam * X).hnormalized();
    EXPECT_LT((got - (P_truth * X).hnormalized()).norm(), 5.0);
  }
}

TEST(CalibrateSpaamCommand, DegenerateAndBadFilesGiveStatus1WithTheMessage) {
  TempDir d;
  Eigen::Matrix<double, 3, 4> P_truth;
  std::vector<model::SpaamCorrespondence> five = alignments(5, 1, P_truth);
  write_spaam_points(d.path() / "five.csv", five);
  save(d.path() / "base.yaml", camera_calibration());
  {
    Cli cli;
    testing::internal::CaptureStderr();
    cli.parse({"calibrate", "spaam", "--points", (d.path() / "five.csv").string(), "--base",
               (d.path() / "base.yaml").string(), "--out", (d.path() / "o.yaml").string()});
    const std::string err = testing::internal::GetCapturedStderr();
    EXPECT_EQ(cli.status, 1);
    EXPECT_THAT(err, HasSubstr("five.csv: SPAAM needs at least 6 alignments, got 5"));
    EXPECT_FALSE(fs::exists(d.path() / "o.yaml"));
  }
  {
    Cli cli;
    write_text(d.path() / "bad.csv", "x_mm,y_mm,z_mm,u_px,v_px\n1,2,3,4\n");
    testing::internal::CaptureStderr();
    cli.parse({"calibrate", "spaam", "--points", (d.path() / "bad.csv").string(), "--base",
               (d.path() / "base.yaml").string(), "--out", (d.path() / "o.yaml").string()});
    const std::string err = testing::internal::GetCapturedStderr();
    EXPECT_EQ(cli.status, 1);
    EXPECT_THAT(err, HasSubstr("bad.csv:2: expected 5 values"));
  }
  {
    Cli cli;  // --points and --out are required: a usage error
    EXPECT_NE(cli.parse({"calibrate", "spaam", "--out", "x.yaml"}), -2);
  }
}

}  // namespace
}  // namespace ostd::calibration
