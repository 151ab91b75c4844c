#pragma once
// The tracking camera's intrinsics and lens distortion (the paper's Eq. 1–3 and its "two
// step" distortion + camera calibration), by Zhang's method from views of a planar board,
// through OpenCV: a checkerboard (findChessboardCorners + cornerSubPix) or a ChArUco board
// (ArUco markers, then the chessboard corners between them). Also reads intrinsics that
// OpenCV's and ROS's own calibration tools wrote, so a camera calibrated elsewhere can be
// used as it is. Pixel (0, 0) is the centre of the top-left pixel, as in OpenCV.
#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "daemon/calibration/calibration_report.hpp"
#include "daemon/common/error.hpp"
#include "daemon/model/camera.hpp"

namespace ostd::calibration {

enum class BoardKind { kCheckerboard, kCharuco };

// A calibration board, as written on the command line:
//   checkerboard:COLSxROWS:SQUARE_MM            COLS × ROWS inner corners
//   charuco:COLSxROWS:SQUARE_MM:MARKER_MM:DICT  COLS × ROWS squares, OpenCV's ChArUco layout
struct BoardSpec {
  BoardKind kind = BoardKind::kCheckerboard;
  int cols = 0;  // checkerboard: inner corners across; charuco: squares across
  int rows = 0;  // checkerboard: inner corners down; charuco: squares down
  double square_mm = 0.0;
  double marker_mm = 0.0;  // charuco only: the markers' black side
  std::string dictionary;  // charuco only: an OpenCV ArUco dictionary name, "DICT_4X4_50" …
  std::string text;        // the spec as given, for messages

  // The board's chessboard corners in its own frame (mm, z = 0), indexed by corner id:
  // row-major over the inner-corner grid, (cols × rows) for a checkerboard and
  // ((cols − 1) × (rows − 1)) for ChArUco, which is OpenCV's own numbering of both.
  std::vector<cv::Point3f> corner_positions() const;
};

// Parses a board spec. Throws ostd::Error naming the value and the expected form, e.g.
// `board "charuco:7x5:30": expected charuco:COLSxROWS:SQUARE_MM:MARKER_MM:DICT …`.
BoardSpec parse_board_spec(const std::string& text);

// The corners of one board found in one image, in matching order.
struct BoardDetection {
  std::vector<cv::Point2f> image_points;   // pixels, refined to sub-pixel
  std::vector<cv::Point3f> object_points;  // board frame, mm
  std::vector<int> corner_ids;             // into BoardSpec::corner_positions()
};

// Finds the board in an 8-bit grey image. std::nullopt when it is not there, or (ChArUco)
// when too few corners are seen to constrain a pose: fewer than kMinCharucoCorners, or
// all on one row or column of the board.
std::optional<BoardDetection> detect_board(const cv::Mat& gray, const BoardSpec& spec);
inline constexpr int kMinCharucoCorners = 6;

// One input image and the name it is reported by (a file name, "frame 12").
struct CameraView {
  std::string name;
  cv::Mat gray;  // CV_8UC1
};

// One view after detection: the board's corners, or why it is left out.
struct DetectedView {
  std::string name;
  std::optional<BoardDetection> detection;
  std::string left_out_reason;  // set when detection is empty
};

struct CameraCalibrationOptions {
  int min_views = 5;        // usable views below this: refused
  double max_rms_px = 1.0;  // overall RMS reprojection error above this: refused
  // CALIB_FIX_ASPECT_RATIO: fx/fy is held at `aspect_ratio`, only fy is estimated.
  bool fix_aspect_ratio = false;
  double aspect_ratio = 1.0;
  bool zero_tangent_dist = false;  // CALIB_ZERO_TANGENT_DIST: p1 = p2 = 0
  // CALIB_FIX_PRINCIPAL_POINT: (cx, cy) held at the image centre as OpenCV puts it,
  // ((width − 1) / 2, (height − 1) / 2).
  bool fix_principal_point = false;
};

struct CalibratedView {
  std::string name;
  bool used = false;                       // false: the board was not found, see left_out_reason
  std::string left_out_reason;             // e.g. "board not found"
  std::vector<cv::Point2f> image_points;   // detected corners
  std::vector<cv::Point2f> reprojected;    // the corners projected with the result
  std::vector<cv::Point3f> object_points;  // board frame, mm
  double rms_px = 0.0;                     // RMS of (detected − reprojected) in this view
  cv::Vec3d rvec, tvec;                    // board → camera pose (Rodrigues, mm)
};

struct CameraCalibrationResult {
  model::Intrinsics intrinsics;  // skew is 0: Zhang's method in OpenCV does not estimate it
  model::Distortion distortion;
  int image_width = 0, image_height = 0;
  double rms_px = 0.0;  // over every corner of every used view
  // One standard deviation of fx fy cx cy k1 k2 p1 p2 k3 as OpenCV estimates them from the
  // residuals; 0 for what an option held fixed.
  std::array<double, 9> std_dev{};
  std::string board;                  // the board spec, as given
  std::vector<CalibratedView> views;  // every input view, in input order, used or not

  int used_views() const;
  std::vector<std::string> left_out() const;  // "name (reason)" of each view left out
};

// The calibration was computed but is not good enough to use; the result is kept so that
// the caller can still show it (the report picture) to help decide what to retake.
class CalibrationRefused : public Error {
 public:
  CalibrationRefused(const std::string& message, CameraCalibrationResult result)
      : Error(message), result_(std::move(result)) {}
  const CameraCalibrationResult& result() const { return result_; }

 private:
  CameraCalibrationResult result_;
};

// Detects the board in one view (for callers that stream frames and do not keep them).
DetectedView detect_view(const CameraView& view, const BoardSpec& spec);

// Zhang's method on the views' detections (cv::calibrateCamera). Views without a board
// are left out and named in the result. Throws ostd::Error when fewer than
// options.min_views views are usable, and CalibrationRefused when the RMS reprojection
// error is above options.max_rms_px; both messages say what to do about it.
CameraCalibrationResult calibrate_camera(const std::vector<DetectedView>& views,
                                         cv::Size image_size, const BoardSpec& spec,
                                         const CameraCalibrationOptions& options);

// The same from images: detects the board in each, then calibrates. Every image must be
// image_size; one that is not is an ostd::Error naming it.
CameraCalibrationResult calibrate_camera(const std::vector<CameraView>& views, cv::Size image_size,
                                         const BoardSpec& spec,
                                         const CameraCalibrationOptions& options);

// The report picture of a camera calibration: every used view's corners with their
// residuals (detected − reprojected), the per-view RMS, the left-out views, K and the
// distortion as text. `refused` marks a result that CalibrationRefused carried.
CalibrationReport camera_calibration_report(const CameraCalibrationResult& result,
                                            double max_rms_px, bool refused);

// Intrinsics written by another tool.
struct ImportedIntrinsics {
  model::Intrinsics intrinsics;
  model::Distortion distortion;
  int image_width = 0, image_height = 0;
  std::string format;  // "OpenCV" or "ROS camera_info"
};

// Reads an OpenCV intrinsics file (cv::FileStorage YAML or XML with camera_matrix,
// distortion_coefficients, image_width, image_height — what OpenCV's calibration sample
// and interactive-calibration write, and ostd's own calibration files) or a ROS
// camera_info YAML (image_width, image_height, camera_matrix {rows, cols, data},
// distortion_model plumb_bob, distortion_coefficients {rows, cols, data}). Four
// distortion coefficients mean k3 = 0; more than five are accepted only when the extra
// ones are zero, since the model has five. Every failure is an ostd::Error that starts
// with the path and names the key.
ImportedIntrinsics import_intrinsics(const std::filesystem::path& path);

}  // namespace ostd::calibration
