#pragma once
// The image input of `ostd calibrate eye` (the paper's section 4.3): pairs of views taken
// at the same moment by the tracking camera and by the virtual-eye camera behind the
// optics, one folder per camera, matched by file name. In each view the shared target —
// the case's square marker or a checkerboard — is found and its pose solved with that
// camera's own intrinsics and distortion, which gives model::EyeCameraPair for Eq. 6–7,
// and the target's edge width on the eye image, the W_eu of Eq. 8.
#include <filesystem>
#include <string>
#include <variant>
#include <vector>

#include <Eigen/Core>
#include <opencv2/aruco.hpp>
#include <opencv2/core/mat.hpp>

#include "daemon/model/calibration.hpp"
#include "daemon/model/eye_camera_solver.hpp"

namespace ostd::calibration {

// The case's square marker: an ArUco marker of a predefined dictionary, its black
// square's side in mm. Pose by ArUco detection with sub-pixel corners and IPPE_SQUARE.
// Its frame is the tracker's: origin at the centre, x right, y up, z towards the viewer.
struct MarkerTarget {
  cv::Ptr<cv::aruco::Dictionary> dictionary;
  int id = 0;
  double size_mm = 50.0;
};

// A checkerboard of cols × rows inner corners (cols ≠ rows, so that its orientation is
// defined up to a half turn) and squares of square_mm. Pose by findChessboardCorners,
// cornerSubPix and solvePnP over all corners. Its frame: origin at the centre of the
// corner grid, x along a row, y along a column, z into the board. Of the half-turn
// ambiguity the order is taken whose first corner is nearer the image's top-left, which
// is the same in both cameras as long as neither is rolled by more than 90° against the
// other (true of any eye and camera that look the same way).
struct CheckerboardTarget {
  int cols = 0;
  int rows = 0;
  double square_mm = 0.0;
};

using EyeCalibrationTarget = std::variant<MarkerTarget, CheckerboardTarget>;

// "checkerboard:COLSxROWS:SQUARE_MM", e.g. "checkerboard:9x6:25" (inner corners).
// Throws ostd::Error naming the spec and what was expected.
CheckerboardTarget parse_checkerboard_spec(const std::string& spec);

// The parts of "DICT:ID:SIZE_MM", e.g. "DICT_4X4_50:0:50". The dictionary name is not
// checked here (the tracker's dictionary_by_name knows the names). Throws ostd::Error.
struct MarkerSpec {
  std::string dictionary;
  int id = 0;
  double size_mm = 0.0;
};
MarkerSpec parse_marker_spec(const std::string& spec);

// The length of the target edge W is measured along, in mm: the marker's side, or the
// board's corner rows, first to last corner, (cols − 1) × square_mm.
double target_edge_mm(const EyeCalibrationTarget& target);

struct TargetView {
  bool found = false;
  std::string problem;  // why not, when !found
  Eigen::Matrix4d T_camera_target = Eigen::Matrix4d::Identity();
  double reprojection_rms_px = 0.0;
  // The target edge on this image in ideal (undistorted) pixels: the mean of the
  // marker's four sides, or of the board's first and last corner rows.
  double edge_px = 0.0;
  std::vector<Eigen::Vector2d> corners_px;  // as detected (distorted image)
};

// Finds the target in a grey (CV_8UC1) image and solves its pose with this camera's
// intrinsics (skew included) and distortion. A view without the target, or whose pose
// reprojects worse than 2 px RMS, is returned with found = false and a problem; only
// invalid arguments throw.
TargetView measure_target(const cv::Mat& gray, const EyeCalibrationTarget& target,
                          const model::Intrinsics& intrinsics, const model::Distortion& distortion);

struct ViewPair {
  std::string name;  // the file name (stem) shared by both views
  std::filesystem::path camera_image, eye_image;
  TargetView camera, eye;
  bool usable() const { return camera.found && eye.found; }
};

struct EyeCalibrationViews {
  std::vector<ViewPair> pairs;  // in name order
  // Image files with no partner of the same stem in the other folder.
  std::vector<std::filesystem::path> unmatched;

  std::vector<model::EyeCameraPair> usable_pairs() const;
  std::vector<double> eye_edge_widths_px() const;  // W_eu of every usable pair
};

// Lists the PNG and JPEG files of both folders, pairs them by stem, decodes each as grey,
// checks its size against its calibration's image_width × image_height and measures the
// target. A view that fails (undecodable, wrong size, no target) makes its pair unusable
// with the reason in that view's problem. Throws ostd::Error for a folder that is
// missing or not a folder, and when no names match at all.
EyeCalibrationViews measure_view_pairs(const std::filesystem::path& camera_dir,
                                       const std::filesystem::path& eye_dir,
                                       const EyeCalibrationTarget& target,
                                       const model::Calibration& camera_calibration,
                                       const model::Calibration& eye_calibration);

}  // namespace ostd::calibration
