// Camera intrinsics (`ostd calibrate camera`): Zhang's method through OpenCV on board views
// rendered through a known lens, the refusals and their messages, the constraint options,
// the import of OpenCV and ROS files, the report picture and the command line.
//
// The truth is webcam_truth(): fx 525, fy 515, (cx, cy) = (327.5, 236), k1 −0.18, k2 0.10,
// p1 0.0015, p2 −0.0010, k3 0, at 640×480. Views have 2 grey levels of sensor noise and
// 0.7 px of blur, which puts the detected corners 0.036 px (checkerboard) and 0.080 px
// (ChArUco, smaller refinement window) RMS from where the lens images them, measured in
// DetectedCornersLieOnTheTruthProjection. From ~800 and ~680 such corners over 15 views,
// OpenCV's own standard deviations of the result are, checkerboard / ChArUco: fx 0.17 /
// 0.43 px (0.03 % / 0.08 %), cx 0.25 / 0.60 px, k1 0.0014 / 0.0034. The tolerances — fx and
// fy within 0.5 %, the principal point within 2 px, k1 within 0.02, p1 and p2 within 0.001
// and the distortion mapping within 0.5 px — are at least 3.3 sigma (cx on ChArUco) and
// mostly 6–15 sigma wide, so a working solver passes with margin on every seed, while a
// broken one (corners in the wrong order, a wrong square size, a lens model applied the
// wrong way) misses them by far more. The views are seeded, so the numbers printed by the
// tests are reproducible.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <CLI/CLI.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "daemon/calibration/calibration_file.hpp"
#include "daemon/calibration/calibration_report.hpp"
#include "daemon/calibration/calibration_store.hpp"
#include "daemon/calibration/camera_calibration.hpp"
#include "daemon/commands/calibrate_camera_command.hpp"
#include "daemon/common/aruco_dictionary.hpp"
#include "daemon/common/error.hpp"
#include "tests/calibration/board_views.hpp"
#include "tests/calibration/file_helpers.hpp"

namespace ostd::calibration {
namespace {

namespace fs = std::filesystem;
using ::testing::AllOf;
using testing::BoardRenderer;
using ::testing::HasSubstr;
using testing::TruthCamera;

using test::kPaperDevice;

// Stated once, used by both board kinds and by the command-line test.
constexpr double kFocalTolerance = 0.005;      // relative, fx and fy
constexpr double kPrincipalTolerancePx = 2.0;  // cx and cy
constexpr double kK1Tolerance = 0.02;
constexpr double kTangentialTolerance = 0.001;  // p1 and p2
// The lens as a whole: how far apart the truth and the estimate put a point, over the
// image. Coefficients trade off against each other (k1 against k2 and k3), the mapping
// they make together is what a calibration is for.
constexpr double kDistortionFieldTolerancePx = 0.5;

class TempDir {
 public:
  TempDir() {
    std::string t = (fs::temp_directory_path() / "ostd-camcal-XXXXXX").string();
    if (mkdtemp(t.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = t;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  fs::path operator/(const std::string& name) const { return path_ / name; }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

struct ViewSet {
  BoardSpec spec;
  std::vector<Eigen::Matrix4d> poses;
  std::vector<CameraView> views;
};

// Rendering is the slow part of these tests, so each board's views are made once.
ViewSet make_views(const std::string& board, int count) {
  ViewSet s;
  s.spec = parse_board_spec(board);
  const BoardRenderer renderer(testing::webcam_truth(), s.spec);
  s.poses = renderer.poses(count);
  for (int k = 0; k < count; ++k) {
    testing::ImagingOptions imaging;
    imaging.seed = 1000 + k;
    char name[32];
    std::snprintf(name, sizeof name, "view%02d.png", k);
    s.views.push_back({name, renderer.render(s.poses[k], imaging)});
    // To look at what the detector was given: OSTD_TEST_VIEWS_DIR=/some/folder.
    if (const char* dump = std::getenv("OSTD_TEST_VIEWS_DIR")) {
      cv::imwrite((fs::path(dump) / (s.spec.text.substr(0, 7) + "-" + name)).string(),
                  s.views.back().gray);
    }
  }
  return s;
}

const ViewSet& checkerboard_views() {
  static const ViewSet s = make_views("checkerboard:9x6:25", 15);
  return s;
}

const ViewSet& charuco_views() {
  static const ViewSet s = make_views("charuco:9x7:25:18:DICT_4X4_50", 15);
  return s;
}

// A view of the desk with no board: what a frame source gives between two poses.
CameraView empty_view(const std::string& name) {
  cv::Mat gray(480, 640, CV_8UC1);
  cv::RNG rng(7);
  rng.fill(gray, cv::RNG::NORMAL, 90, 2);
  return {name, gray};
}

const cv::Size kImageSize(640, 480);

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// The largest distance between where two lenses put the same ray, over a grid of the
// image: the distortion as a mapping, independent of how it is split into coefficients.
// The grid leaves out the outer eighth of each side: the views' corners reach it only
// sparsely (the paper margin keeps them inside), so there the estimate is extrapolated and
// k2 and k3 trade off freely; that is a property of the views, not of the solver.
double distortion_field_difference(const TruthCamera& truth, const CameraCalibrationResult& r) {
  double worst = 0;
  for (int v = 60; v <= 420; v += 20) {
    for (int u = 80; u <= 560; u += 20) {
      // The undistorted normalised ray of the truth camera's pixel (u, v), approximately:
      // the comparison is of the two distortions at the same ray, so any ray will do.
      const Eigen::Vector2d xy((u - truth.K.cx) / truth.K.fx, (v - truth.K.cy) / truth.K.fy);
      const Eigen::Vector2d a = truth.dist.distort(xy);
      const Eigen::Vector2d b = r.distortion.distort(xy);
      worst =
          std::max(worst, std::hypot((a.x() - b.x()) * truth.K.fx, (a.y() - b.y()) * truth.K.fy));
    }
  }
  return worst;
}

void print_errors(const char* what, const TruthCamera& t, const CameraCalibrationResult& r) {
  std::cout << what << ": RMS " << r.rms_px << " px; fx " << r.intrinsics.fx << " ("
            << 100 * (r.intrinsics.fx / t.K.fx - 1) << " %, sd " << r.std_dev[0] << "), fy "
            << r.intrinsics.fy << " (" << 100 * (r.intrinsics.fy / t.K.fy - 1) << " %, sd "
            << r.std_dev[1] << "), cx " << r.intrinsics.cx << " (sd " << r.std_dev[2] << "), cy "
            << r.intrinsics.cy << " (sd " << r.std_dev[3] << "), k1 " << r.distortion.k1 << " (sd "
            << r.std_dev[4] << "), k2 " << r.distortion.k2 << ", p1 " << r.distortion.p1 << ", p2 "
            << r.distortion.p2 << ", k3 " << r.distortion.k3 << "; distortion field "
            << distortion_field_difference(t, r) << " px" << std::endl;
}

void expect_truth(const TruthCamera& t, const CameraCalibrationResult& r) {
  EXPECT_NEAR(r.intrinsics.fx / t.K.fx, 1.0, kFocalTolerance);
  EXPECT_NEAR(r.intrinsics.fy / t.K.fy, 1.0, kFocalTolerance);
  EXPECT_NEAR(r.intrinsics.cx, t.K.cx, kPrincipalTolerancePx);
  EXPECT_NEAR(r.intrinsics.cy, t.K.cy, kPrincipalTolerancePx);
  EXPECT_NEAR(r.distortion.k1, t.dist.k1, kK1Tolerance);
  EXPECT_NEAR(r.distortion.p1, t.dist.p1, kTangentialTolerance);
  EXPECT_NEAR(r.distortion.p2, t.dist.p2, kTangentialTolerance);
  EXPECT_LT(distortion_field_difference(t, r), kDistortionFieldTolerancePx);
  // The residual is the corner noise, not a model error.
  EXPECT_LT(r.rms_px, 0.1);
}

// ---- the corners ------------------------------------------------------------------------

TEST(CameraCalibration, DetectedCornersLieOnTheTruthProjection) {
  for (const ViewSet* set : {&checkerboard_views(), &charuco_views()}) {
    const BoardRenderer renderer(testing::webcam_truth(), set->spec);
    double sum_sq = 0;
    size_t n = 0;
    for (size_t k = 0; k < set->views.size(); ++k) {
      const std::optional<BoardDetection> d = detect_board(set->views[k].gray, set->spec);
      ASSERT_TRUE(d) << set->spec.text << " " << set->views[k].name;
      const std::vector<cv::Point2f> truth = renderer.project_corners(set->poses[k]);
      for (size_t i = 0; i < d->image_points.size(); ++i) {
        // A checkerboard's corners may come in any of the orders that look alike (the
        // board turned or seen from the other side); ChArUco's ids say which corner each
        // is. Corners are ≥ 20 px apart, so the nearest truth corner is the right one.
        const int id = d->corner_ids[i];
        double e = 1e9;
        for (const cv::Point2f& t : truth) e = std::min(e, cv::norm(d->image_points[i] - t));
        if (set->spec.kind == BoardKind::kCharuco) {
          EXPECT_LT(cv::norm(d->image_points[i] - truth[id]), 0.5)
              << set->views[k].name << " id " << id;
        }
        sum_sq += e * e;
        ++n;
      }
    }
    const double rms = std::sqrt(sum_sq / n);
    std::cout << set->spec.text << ": " << n << " corners, RMS " << rms
              << " px from the truth projection" << std::endl;
    EXPECT_LT(rms, 0.1) << set->spec.text;
  }
}

// ---- recovering the truth ---------------------------------------------------------------

TEST(CameraCalibration, CheckerboardRecoversTheTruthIntrinsicsAndDistortion) {
  const ViewSet& s = checkerboard_views();
  const CameraCalibrationResult r = calibrate_camera(s.views, kImageSize, s.spec, {});
  print_errors("checkerboard", testing::webcam_truth(), r);
  EXPECT_EQ(r.used_views(), 15);
  expect_truth(testing::webcam_truth(), r);
}

TEST(CameraCalibration, CharucoRecoversTheTruthIntrinsicsAndDistortion) {
  const ViewSet& s = charuco_views();
  const CameraCalibrationResult r = calibrate_camera(s.views, kImageSize, s.spec, {});
  print_errors("charuco", testing::webcam_truth(), r);
  EXPECT_EQ(r.used_views(), 15);
  expect_truth(testing::webcam_truth(), r);
}

TEST(CameraCalibration, ReportsEveryViewsErrorAndTheOverallRms) {
  const ViewSet& s = checkerboard_views();
  // One view's corners moved by a wrong amount, as a bent or moving board would: it must
  // be the view with the largest error, and the overall RMS must include it.
  std::vector<DetectedView> detected;
  for (const CameraView& v : s.views) detected.push_back(detect_view(v, s.spec));
  ASSERT_TRUE(detected[4].detection);
  cv::RNG rng(3);
  for (cv::Point2f& p : detected[4].detection->image_points) {
    p += cv::Point2f(rng.gaussian(0.6), rng.gaussian(0.6));
  }
  const CameraCalibrationResult r = calibrate_camera(detected, kImageSize, s.spec, {});
  ASSERT_EQ(r.views.size(), s.views.size());
  double sum_sq = 0;
  size_t n = 0;
  for (size_t k = 0; k < r.views.size(); ++k) {
    const CalibratedView& v = r.views[k];
    EXPECT_EQ(v.name, s.views[k].name);
    ASSERT_TRUE(v.used);
    ASSERT_EQ(v.reprojected.size(), v.image_points.size());
    double view_sq = 0;
    for (size_t i = 0; i < v.image_points.size(); ++i) {
      const cv::Point2f d = v.image_points[i] - v.reprojected[i];
      view_sq += d.dot(d);
    }
    EXPECT_NEAR(v.rms_px, std::sqrt(view_sq / v.image_points.size()), 1e-9);
    EXPECT_GT(v.rms_px, 0.0);
    if (k != 4) {
      EXPECT_LT(v.rms_px, r.views[4].rms_px) << v.name;
      EXPECT_LT(v.rms_px, 0.15) << v.name;
    }
    sum_sq += view_sq;
    n += v.image_points.size();
  }
  std::cout << "perturbed view04: " << r.views[4].rms_px << " px, overall " << r.rms_px << " px"
            << std::endl;
  EXPECT_GT(r.views[4].rms_px, 0.5);
  EXPECT_NEAR(r.rms_px, std::sqrt(sum_sq / n), 1e-9);
}

// ---- views left out and refusals --------------------------------------------------------

TEST(CameraCalibration, AViewWithoutTheBoardIsLeftOutAndNamed) {
  for (const ViewSet* set : {&checkerboard_views(), &charuco_views()}) {
    std::vector<CameraView> views = set->views;
    views.insert(views.begin() + 3, empty_view("desk-only.png"));
    const CameraCalibrationResult r = calibrate_camera(views, kImageSize, set->spec, {});
    ASSERT_EQ(r.views.size(), 16u);
    EXPECT_EQ(r.used_views(), 15);
    EXPECT_FALSE(r.views[3].used);
    EXPECT_EQ(r.views[3].name, "desk-only.png");
    EXPECT_THAT(r.views[3].left_out_reason, HasSubstr("board not found"));
    ASSERT_EQ(r.left_out().size(), 1u);
    EXPECT_THAT(r.left_out()[0], AllOf(HasSubstr("desk-only.png"), HasSubstr("board not found")));
    expect_truth(testing::webcam_truth(), r);
  }
}

TEST(CameraCalibration, TooFewUsableViewsAreRefusedWithWhatToDo) {
  const ViewSet& s = checkerboard_views();
  const std::vector<CameraView> views = {s.views[0], s.views[1], empty_view("blank.png"),
                                         s.views[2]};
  const std::string message = error_of([&] { calibrate_camera(views, kImageSize, s.spec, {}); });
  EXPECT_THAT(message,
              AllOf(HasSubstr("only 3 of 4 views show the board checkerboard:9x6:25"),
                    HasSubstr("at least 5 are needed"), HasSubstr("blank.png (board not found)"),
                    HasSubstr("--min-views"), HasSubstr("Take more views")));
  // The minimum is the option's, not a constant: the same views pass with 3.
  CameraCalibrationOptions lenient;
  lenient.min_views = 3;
  lenient.max_rms_px = 10;
  EXPECT_EQ(calibrate_camera(views, kImageSize, s.spec, lenient).used_views(), 3);
}

TEST(CameraCalibration, AnRmsAboveTheLimitIsRefusedAndTheResultKept) {
  const ViewSet& s = checkerboard_views();
  CameraCalibrationOptions strict;
  strict.max_rms_px = 0.001;  // below any real corner noise
  try {
    calibrate_camera(s.views, kImageSize, s.spec, strict);
    FAIL() << "expected CalibrationRefused";
  } catch (const CalibrationRefused& e) {
    EXPECT_THAT(std::string(e.what()),
                AllOf(HasSubstr("RMS reprojection error"), HasSubstr("above the limit of 0.001 px"),
                      HasSubstr("worst views: view"), HasSubstr("--max-rms")));
    EXPECT_EQ(e.result().used_views(), 15);
    EXPECT_GT(e.result().rms_px, strict.max_rms_px);
  }
}

TEST(CameraCalibration, BadBoardSpecsAreRefusedNamingTheValueAndTheForm) {
  const std::string checker_form = "expected checkerboard:COLSxROWS:SQUARE_MM";
  const std::string charuco_form = "expected charuco:COLSxROWS:SQUARE_MM:MARKER_MM:DICT";
  const struct {
    std::string spec, expected1, expected2;
  } cases[] = {
      {"chess:9x6:25", "unknown board type \"chess\"", checker_form},
      {"checkerboard:9x6", "1 fields after the type instead of 2", checker_form},
      {"checkerboard:9by6:25", "size \"9by6\" is not COLSxROWS", checker_form},
      {"checkerboard:9x6:-25", "square size \"-25\"", checker_form},
      {"checkerboard:9x6:25mm", "square size \"25mm\"", checker_form},
      {"checkerboard:2x6:25", "at least 3 are needed", checker_form},
      {"charuco:7x5:30", "2 fields after the type instead of 4", charuco_form},
      {"charuco:7x5:30:32:DICT_4X4_50", "must be smaller than the square", charuco_form},
      {"charuco:7x5:30:22:DICT_4X4_51", "unknown ArUco dictionary \"DICT_4X4_51\"", charuco_form},
      {"charuco:12x10:30:22:DICT_4X4_50", "60 markers but DICT_4X4_50 only 50", charuco_form},
  };
  for (const auto& c : cases) {
    const std::string message = error_of([&] { parse_board_spec(c.spec); });
    EXPECT_THAT(message, AllOf(HasSubstr("board \"" + c.spec + "\""), HasSubstr(c.expected1),
                               HasSubstr(c.expected2)))
        << c.spec;
  }
  const BoardSpec good = parse_board_spec("charuco:7x5:30:22.5:DICT_5X5_100");
  EXPECT_EQ(good.kind, BoardKind::kCharuco);
  EXPECT_EQ(good.cols, 7);
  EXPECT_EQ(good.rows, 5);
  EXPECT_EQ(good.square_mm, 30.0);
  EXPECT_EQ(good.marker_mm, 22.5);
  EXPECT_EQ(aruco_dictionary_id(good.dictionary), 5);  // cv::aruco::DICT_5X5_100
  EXPECT_EQ(aruco_dictionary_id("DICT_APRILTAG_36h11"), 20);
  EXPECT_EQ(parse_board_spec("checkerboard:9x6:25").corner_positions().size(), 54u);
  EXPECT_EQ(good.corner_positions().size(), 24u);
}

// ---- constraints ------------------------------------------------------------------------

TEST(CameraCalibration, FixedAspectRatioHoldsFxOverFy) {
  const ViewSet& s = checkerboard_views();
  const CameraCalibrationResult free = calibrate_camera(s.views, kImageSize, s.spec, {});
  // The truth's pixels are not square (525/515), and the free result sees it.
  EXPECT_NEAR(free.intrinsics.fx / free.intrinsics.fy, 525.0 / 515.0, 0.002);
  CameraCalibrationOptions o;
  o.fix_aspect_ratio = true;
  o.max_rms_px = 10;  // a constraint that is wrong for the lens raises the residual
  for (double ratio : {1.0, 1.05}) {
    o.aspect_ratio = ratio;
    const CameraCalibrationResult r = calibrate_camera(s.views, kImageSize, s.spec, o);
    EXPECT_NEAR(r.intrinsics.fx / r.intrinsics.fy, ratio, 1e-9);
    EXPECT_GT(r.rms_px, free.rms_px);
  }
}

TEST(CameraCalibration, ZeroTangentialDistortionHoldsP1AndP2AtZero) {
  const ViewSet& s = checkerboard_views();
  const CameraCalibrationResult free = calibrate_camera(s.views, kImageSize, s.spec, {});
  EXPECT_GT(std::abs(free.distortion.p1), 0.0005);  // the truth has p1 = 0.0015
  CameraCalibrationOptions o;
  o.zero_tangent_dist = true;
  const CameraCalibrationResult r = calibrate_camera(s.views, kImageSize, s.spec, o);
  EXPECT_EQ(r.distortion.p1, 0.0);
  EXPECT_EQ(r.distortion.p2, 0.0);
  EXPECT_EQ(r.std_dev[6], 0.0);
}

TEST(CameraCalibration, FixedPrincipalPointHoldsTheImageCentre) {
  const ViewSet& s = checkerboard_views();
  CameraCalibrationOptions o;
  o.fix_principal_point = true;
  o.max_rms_px = 10;
  const CameraCalibrationResult r = calibrate_camera(s.views, kImageSize, s.spec, o);
  // The truth's principal point is (327.5, 236), 8 px and 3.5 px from the centre.
  EXPECT_DOUBLE_EQ(r.intrinsics.cx, 319.5);
  EXPECT_DOUBLE_EQ(r.intrinsics.cy, 239.5);
}

// ---- import -----------------------------------------------------------------------------

TEST(CameraCalibration, ImportsAnOpenCvIntrinsicsFile) {
  TempDir dir;
  const fs::path file = dir / "opencv.yml";
  {
    // What OpenCV's calibration sample writes, extra keys and a 5×1 column included.
    cv::FileStorage out(file.string(), cv::FileStorage::WRITE);
    out << "calibration_time"
        << "Thu Jan  1 00:00:00 2026";
    out << "image_width" << 1280 << "image_height" << 720;
    out << "camera_matrix"
        << (cv::Mat_<double>(3, 3) << 900.5, 0, 640.25, 0, 901.75, 360.5, 0, 0, 1);
    out << "distortion_coefficients"
        << (cv::Mat_<double>(5, 1) << -0.21, 0.07, 0.001, -0.002, 0.01);
    out << "avg_reprojection_error" << 0.21;
  }
  const ImportedIntrinsics r = import_intrinsics(file);
  EXPECT_EQ(r.format, "OpenCV");
  EXPECT_EQ(r.image_width, 1280);
  EXPECT_EQ(r.image_height, 720);
  EXPECT_EQ(r.intrinsics.fx, 900.5);
  EXPECT_EQ(r.intrinsics.fy, 901.75);
  EXPECT_EQ(r.intrinsics.cx, 640.25);
  EXPECT_EQ(r.intrinsics.cy, 360.5);
  EXPECT_EQ(r.distortion.k1, -0.21);
  EXPECT_EQ(r.distortion.p2, -0.002);
  EXPECT_EQ(r.distortion.k3, 0.01);

  // An XML file with four coefficients means k3 = 0.
  const fs::path xml = dir / "opencv.xml";
  {
    cv::FileStorage out(xml.string(), cv::FileStorage::WRITE);
    out << "image_width" << 640 << "image_height" << 480;
    out << "camera_matrix" << (cv::Mat_<double>(3, 3) << 500, 0, 320, 0, 500, 240, 0, 0, 1);
    out << "distortion_coefficients" << (cv::Mat_<double>(1, 4) << -0.1, 0.02, 0, 0);
  }
  EXPECT_EQ(import_intrinsics(xml).distortion.k1, -0.1);
  EXPECT_EQ(import_intrinsics(xml).distortion.k3, 0.0);

  // ostd's own files are OpenCV files too: a calibration round-trips.
  const model::Calibration paper = load_calibration(kPaperDevice);
  const ImportedIntrinsics own = import_intrinsics(kPaperDevice);
  EXPECT_EQ(own.intrinsics.fx, paper.camera.fx);
  EXPECT_EQ(own.intrinsics.skew, paper.camera.skew);
  EXPECT_EQ(own.image_width, 640);

  // Eight coefficients with a rational term the model cannot hold: refused, by name.
  const fs::path rational = dir / "rational.yml";
  {
    cv::FileStorage out(rational.string(), cv::FileStorage::WRITE);
    out << "image_width" << 640 << "image_height" << 480;
    out << "camera_matrix" << (cv::Mat_<double>(3, 3) << 500, 0, 320, 0, 500, 240, 0, 0, 1);
    out << "distortion_coefficients" << (cv::Mat_<double>(1, 8) << -0.1, 0.02, 0, 0, 0, 0.3, 0, 0);
  }
  EXPECT_THAT(error_of([&] { import_intrinsics(rational); }),
              AllOf(HasSubstr(rational.string()), HasSubstr("distortion_coefficients"),
                    HasSubstr("coefficient 6 of 8 is not zero")));
}

// The ROS camera_info YAML as camera_calibration_parsers writes it.
std::string ros_camera_info(const std::string& model, const std::string& drop_key = "") {
  std::string text =
      "image_width: 752\n"
      "image_height: 480\n"
      "camera_name: narrow_stereo/left\n"
      "camera_matrix:\n"
      "  rows: 3\n"
      "  cols: 3\n"
      "  data: [430.15, 0, 373.25, 0, 429.5, 254.75, 0, 0, 1]\n"
      "distortion_model: " +
      model +
      "\n"
      "distortion_coefficients:\n"
      "  rows: 1\n"
      "  cols: 5\n"
      "  data: [-0.297, 0.0697, 0.000511, -0.00013, 0]\n"
      "rectification_matrix:\n"
      "  rows: 3\n"
      "  cols: 3\n"
      "  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
      "projection_matrix:\n"
      "  rows: 3\n"
      "  cols: 4\n"
      "  data: [430.15, 0, 373.25, 0, 0, 429.5, 254.75, 0, 0, 0, 1, 0]\n";
  if (!drop_key.empty()) {
    const size_t at = text.find(drop_key + ":");
    text.erase(at, text.find('\n', at) + 1 - at);
  }
  return text;
}

TEST(CameraCalibration, ImportsARosCameraInfoFile) {
  TempDir dir;
  const fs::path file = dir / "left.yaml";
  std::ofstream(file) << ros_camera_info("plumb_bob");
  const ImportedIntrinsics r = import_intrinsics(file);
  EXPECT_EQ(r.format, "ROS camera_info");
  EXPECT_EQ(r.image_width, 752);
  EXPECT_EQ(r.image_height, 480);
  EXPECT_EQ(r.intrinsics.fx, 430.15);
  EXPECT_EQ(r.intrinsics.fy, 429.5);
  EXPECT_EQ(r.intrinsics.cx, 373.25);
  EXPECT_EQ(r.intrinsics.cy, 254.75);
  EXPECT_EQ(r.distortion.k1, -0.297);
  EXPECT_EQ(r.distortion.k2, 0.0697);
  EXPECT_EQ(r.distortion.p1, 0.000511);
  EXPECT_EQ(r.distortion.p2, -0.00013);
  EXPECT_EQ(r.distortion.k3, 0.0);

  std::ofstream(dir / "fisheye.yaml") << ros_camera_info("equidistant");
  EXPECT_THAT(error_of([&] { import_intrinsics(dir / "fisheye.yaml"); }),
              AllOf(HasSubstr((dir / "fisheye.yaml").string()), HasSubstr("distortion_model"),
                    HasSubstr("\"equidistant\" is not supported; expected plumb_bob")));
  std::ofstream(dir / "nowidth.yaml") << ros_camera_info("plumb_bob", "image_width");
  EXPECT_THAT(error_of([&] { import_intrinsics(dir / "nowidth.yaml"); }),
              AllOf(HasSubstr((dir / "nowidth.yaml").string()), HasSubstr("image_width: missing")));
  std::ofstream(dir / "broken.yaml") << "camera_matrix: [1, 2\n";
  EXPECT_THAT(error_of([&] { import_intrinsics(dir / "broken.yaml"); }),
              HasSubstr((dir / "broken.yaml").string()));
  EXPECT_THAT(error_of([&] { import_intrinsics(dir / "absent.yaml"); }),
              AllOf(HasSubstr("absent.yaml"), HasSubstr("no such file")));
}

// ---- the report picture -----------------------------------------------------------------

TEST(CameraCalibration, TheReportShowsTheResidualsWhereTheCornersAre) {
  const ViewSet& s = checkerboard_views();
  std::vector<CameraView> views = s.views;
  views.push_back(empty_view("desk-only.png"));
  const CameraCalibrationResult r = calibrate_camera(views, kImageSize, s.spec, {});
  const CalibrationReport report = camera_calibration_report(r, 1.0, false);
  TempDir dir;
  const fs::path png = dir / "camera.report.png";
  write_report_png(png, report);
  const cv::Mat img = cv::imread(png.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  const ReportLayout layout = report_layout(report);
  EXPECT_EQ(img.size(), layout.canvas);
  EXPECT_GE(layout.image_area.width, 640);
  EXPECT_GE(layout.canvas.height, layout.image_area.y + 480 + 200);

  const auto is = [&](cv::Point p, const cv::Scalar& c) {
    const cv::Vec3b& v = img.at<cv::Vec3b>(p);
    return v[0] == c[0] && v[1] == c[1] && v[2] == c[2];
  };
  // Every drawn corner is a coloured dot; the image area elsewhere is background.
  size_t corners = 0, drawn = 0;
  for (const CalibratedView& v : r.views) {
    for (const cv::Point2f& p : v.image_points) {
      const cv::Point2d c = layout.to_canvas(p);
      ++corners;
      drawn += is(cv::Point(std::lround(c.x), std::lround(c.y)), kReportImageBackground) ? 0 : 1;
    }
  }
  EXPECT_EQ(drawn, corners);
  // No board is ever in the image's top-left corner (the paper margin keeps it 6 px in).
  EXPECT_TRUE(is(layout.image_area.tl() + cv::Point(2, 2), kReportImageBackground));
  // The left-out view is marked in red in the chart.
  int red = 0;
  const cv::Mat chart = img(layout.chart_area);
  for (int y = 0; y < chart.rows; ++y) {
    for (int x = 0; x < chart.cols; ++x) {
      const cv::Vec3b& v = chart.at<cv::Vec3b>(y, x);
      red += v[2] > 200 && v[1] < 120 && v[0] < 120 ? 1 : 0;
    }
  }
  EXPECT_GT(red, 10);
}

// ---- the command line -------------------------------------------------------------------

struct CliRun {
  int status = -1;
  std::string out, err;
};

CliRun run_cli(std::vector<std::string> argv) {
  CLI::App app{"ostd"};
  CLI::App* calibrate = app.add_subcommand("calibrate", "Calibrations");
  CliRun run;
  ostd::commands::add_calibrate_camera_command(*calibrate, run.status);
  argv.insert(argv.begin(), "ostd");
  std::vector<char*> c_argv;
  c_argv.reserve(argv.size());
  for (std::string& a : argv) c_argv.push_back(a.data());
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  // The capture is released whatever parse() does, or gtest's own output would vanish.
  try {
    app.parse(static_cast<int>(c_argv.size()), c_argv.data());
  } catch (...) {
    run.out = ::testing::internal::GetCapturedStdout();
    run.err = ::testing::internal::GetCapturedStderr();
    throw;
  }
  run.out = ::testing::internal::GetCapturedStdout();
  run.err = ::testing::internal::GetCapturedStderr();
  return run;
}

TEST(CameraCalibration, CommandCalibratesFromAFolderOfImages) {
  const ViewSet& s = checkerboard_views();
  TempDir dir;
  fs::create_directory(dir / "views");
  for (const CameraView& v : s.views) cv::imwrite((dir / "views" / v.name).string(), v.gray);
  cv::imwrite((dir / "views" / "view99-desk.png").string(), empty_view("").gray);
  std::ofstream(dir / "views" / "notes.txt") << "not an image";
  const fs::path out = dir / "camera.yaml";

  const CliRun run =
      run_cli({"calibrate", "camera", "--images", (dir / "views").string(), "--board",
               "checkerboard:9x6:25", "--out", out.string(), "--base", kPaperDevice.string()});
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_THAT(run.out, AllOf(HasSubstr("16 views, 15 used, 1 left out"),
                             HasSubstr("left out: view99-desk.png (board not found)"),
                             HasSubstr("view07.png"), HasSubstr("RMS reprojection error"),
                             HasSubstr("camera_matrix: fx 52"), HasSubstr("k1 -0.1")));
  // Written through the store, with its RMS: a later calibration can be rolled back to it.
  const calibration::StoreListing listing = calibration::CalibrationStore(out).list();
  ASSERT_EQ(listing.history.size(), 1u);
  EXPECT_EQ(listing.history.front().record.method, "camera-zhang-checkerboard");
  EXPECT_TRUE(listing.history.front().record.rms_px.has_value());
  const model::Calibration c = load_calibration(out);
  const TruthCamera t = testing::webcam_truth();
  EXPECT_NEAR(c.camera.fx / t.K.fx, 1.0, kFocalTolerance);
  EXPECT_NEAR(c.camera.fy / t.K.fy, 1.0, kFocalTolerance);
  EXPECT_NEAR(c.camera.cx, t.K.cx, kPrincipalTolerancePx);
  EXPECT_NEAR(c.camera.cy, t.K.cy, kPrincipalTolerancePx);
  EXPECT_NEAR(c.distortion.k1, t.dist.k1, kK1Tolerance);
  EXPECT_EQ(c.image_width, 640);
  EXPECT_EQ(c.image_height, 480);
  // The eye/display part is the base's, untouched.
  const model::Calibration paper = load_calibration(kPaperDevice);
  EXPECT_EQ(c.T_eye_cam, paper.T_eye_cam);
  EXPECT_EQ(c.scale_factor, paper.scale_factor);
  EXPECT_EQ(c.display_width, 430);
  // The report goes next to the calibration by default.
  const cv::Mat report = cv::imread((dir / "camera.report.png").string());
  EXPECT_FALSE(report.empty());
}

TEST(CameraCalibration, CommandTakesEveryNthFrameOfAFrameSource) {
  const ViewSet& s = checkerboard_views();
  TempDir dir;
  for (const CameraView& v : s.views) cv::imwrite((dir / v.name).string(), v.gray);
  const fs::path out = dir / "out" / "camera.yaml";
  fs::create_directory(dir / "out");
  const CliRun run =
      run_cli({"calibrate", "camera", "--input", "images:" + dir.path().string(), "--every", "2",
               "--views", "7", "--board", "checkerboard:9x6:25", "--out", out.string()});
  ASSERT_EQ(run.status, 0) << run.err;
  // Frames 0, 2, … 12: seven of the fifteen, named by their sequence number.
  EXPECT_THAT(run.out,
              AllOf(HasSubstr("7 views, 7 used, 0 left out"), HasSubstr("frame 12"),
                    ::testing::Not(HasSubstr("frame 1 ")), ::testing::Not(HasSubstr("frame 14"))));
  EXPECT_NEAR(load_calibration(out).camera.fx / 525.0, 1.0, kFocalTolerance);
}

TEST(CameraCalibration, CommandRefusesTooFewViewsAndWritesNothing) {
  const ViewSet& s = checkerboard_views();
  TempDir dir;
  for (int k = 0; k < 3; ++k) cv::imwrite((dir / s.views[k].name).string(), s.views[k].gray);
  const fs::path out = dir / "camera.yaml";
  const CliRun run = run_cli({"calibrate", "camera", "--images", dir.path().string(), "--board",
                              "checkerboard:9x6:25", "--out", out.string()});
  EXPECT_EQ(run.status, 1);
  EXPECT_THAT(run.err, AllOf(HasSubstr("ostd calibrate camera:"), HasSubstr("only 3 of 3 views"),
                             HasSubstr("--min-views")));
  EXPECT_FALSE(fs::exists(out));

  // A bad board is the board's message, with status 1 as well.
  const CliRun bad = run_cli({"calibrate", "camera", "--images", dir.path().string(), "--board",
                              "checkerboard:9x6", "--out", out.string()});
  EXPECT_EQ(bad.status, 1);
  EXPECT_THAT(bad.err, HasSubstr("board \"checkerboard:9x6\""));
  // No input at all is a usage error, which main turns into exit status 2.
  EXPECT_THROW(
      run_cli({"calibrate", "camera", "--board", "checkerboard:9x6:25", "--out", out.string()}),
      CLI::RequiredError);
}

TEST(CameraCalibration, CommandImportsRosIntrinsicsKeepingTheBase) {
  TempDir dir;
  std::ofstream(dir / "left.yaml") << ros_camera_info("plumb_bob");
  const fs::path out = dir / "imported.yaml";
  const CliRun run = run_cli(
      {"calibrate", "camera", "--import", (dir / "left.yaml").string(), "--out", out.string()});
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_THAT(run.out, HasSubstr("ROS camera_info"));
  // Written through the store: the result is also the newest history entry, so a
  // later calibration can be rolled back to this one.
  const calibration::StoreListing listing = calibration::CalibrationStore(out).list();
  ASSERT_EQ(listing.history.size(), 1u);
  EXPECT_EQ(listing.history.front().record.method, "camera-import-ros");
  EXPECT_FALSE(listing.history.front().record.rms_px.has_value()) << "an import measures nothing";
  const model::Calibration c = load_calibration(out);
  EXPECT_EQ(c.camera.fx, 430.15);
  EXPECT_EQ(c.distortion.k1, -0.297);
  EXPECT_EQ(c.image_width, 752);
  // No --base: the neutral eye/display part the help text promises.
  EXPECT_TRUE(c.T_eye_cam.isIdentity());
  EXPECT_EQ(c.scale_factor, 1.0);
  EXPECT_EQ(c.display_width, 430);
  EXPECT_EQ(c.display_height, 240);
}

}  // namespace
}  // namespace ostd::calibration
