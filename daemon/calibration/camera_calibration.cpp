#include "daemon/calibration/camera_calibration.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <set>
#include <sstream>
#include <system_error>
#include <utility>

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/calibration/yaml_limits.hpp"
#include "daemon/common/aruco_dictionary.hpp"

namespace ostd::calibration {

namespace fs = std::filesystem;

namespace {

constexpr const char* kCheckerboardForm =
    "checkerboard:COLSxROWS:SQUARE_MM (inner corners across and down, square side in mm, "
    "e.g. checkerboard:9x6:25)";
constexpr const char* kCharucoForm =
    "charuco:COLSxROWS:SQUARE_MM:MARKER_MM:DICT (squares across and down, square and marker "
    "side in mm, an ArUco dictionary, e.g. charuco:7x5:30:22:DICT_4X4_50)";

std::string fixed(double v, int decimals) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(decimals) << v;
  return out.str();
}

std::vector<std::string> split(const std::string& text, char sep) {
  std::vector<std::string> parts;
  size_t start = 0;
  while (true) {
    const size_t at = text.find(sep, start);
    parts.push_back(text.substr(start, at == std::string::npos ? std::string::npos : at - start));
    if (at == std::string::npos) return parts;
    start = at + 1;
  }
}

// A whole-string positive integer or number; std::nullopt for anything else ("9x", "1e",
// "-3", "nan"), so that a typo is a message instead of a silently different board.
std::optional<int> parse_positive_int(const std::string& s) {
  const auto digit = [](unsigned char c) { return c >= '0' && c <= '9'; };
  if (s.empty() || s.size() > 6 || !std::all_of(s.begin(), s.end(), digit)) return {};
  const int v = std::stoi(s);
  return v > 0 ? std::optional<int>(v) : std::nullopt;
}

std::optional<double> parse_positive_number(const std::string& s) {
  if (s.empty()) return {};
  size_t used = 0;
  double v = 0;
  try {
    v = std::stod(s, &used);
  } catch (const std::exception&) {
    return {};
  }
  if (used != s.size() || !std::isfinite(v) || !(v > 0)) return {};
  return v;
}

cv::Ptr<cv::aruco::CharucoBoard> make_charuco(const BoardSpec& spec) {
  return cv::aruco::CharucoBoard::create(
      spec.cols, spec.rows, static_cast<float>(spec.square_mm), static_cast<float>(spec.marker_mm),
      cv::aruco::getPredefinedDictionary(aruco_dictionary_id(spec.dictionary)));
}

// The half-size of cornerSubPix's search window: large enough to average the noise over
// the two edges through a corner, small enough that the window never reaches the next
// corner, whose edges would pull the estimate towards it.
int subpixel_half_window(const std::vector<cv::Point2f>& corners, int cols) {
  double spacing = 1e9;
  for (size_t i = 0; i + 1 < corners.size(); ++i) {
    if (static_cast<int>(i % cols) != cols - 1) {
      spacing = std::min(spacing, static_cast<double>(cv::norm(corners[i + 1] - corners[i])));
    }
  }
  return std::clamp(static_cast<int>(0.4 * spacing), 2, 11);
}

// Refines ChArUco corners with cornerSubPix. OpenCV 4.6's interpolateCornersCharuco
// returns its corners half a pixel off in x and y (measured on rendered boards, where the
// truth is known), so they are refined again here from where it put them. The window
// must stay inside the white margin between a corner and the markers next to it: a
// marker's edges inside it would pull the corner towards them.
void charuco_subpixel(const cv::Mat& gray, const BoardSpec& spec,
                      std::vector<cv::Point2f>& corners) {
  double spacing = 1e9;
  for (size_t i = 0; i < corners.size(); ++i) {
    for (size_t j = i + 1; j < corners.size(); ++j) {
      spacing = std::min(spacing, static_cast<double>(cv::norm(corners[i] - corners[j])));
    }
  }
  const double margin_px = spacing * (spec.square_mm - spec.marker_mm) / (2.0 * spec.square_mm);
  const int half = std::clamp(static_cast<int>(0.8 * margin_px), 2, 11);
  cv::cornerSubPix(gray, corners, cv::Size(half, half), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 40, 0.001));
}

std::optional<BoardDetection> detect_checkerboard(const cv::Mat& gray, const BoardSpec& spec) {
  std::vector<cv::Point2f> corners;
  const int flags = cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE |
                    cv::CALIB_CB_FAST_CHECK;  // a view without a board is rejected quickly
  if (!cv::findChessboardCorners(gray, cv::Size(spec.cols, spec.rows), corners, flags)) return {};
  const int half = subpixel_half_window(corners, spec.cols);
  cv::cornerSubPix(gray, corners, cv::Size(half, half), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 40, 0.001));
  const std::vector<cv::Point3f> positions = spec.corner_positions();
  BoardDetection d;
  d.image_points = corners;
  for (size_t i = 0; i < corners.size(); ++i) {
    d.corner_ids.push_back(static_cast<int>(i));
    d.object_points.push_back(positions[i]);
  }
  return d;
}

std::optional<BoardDetection> detect_charuco(const cv::Mat& gray, const BoardSpec& spec) {
  const cv::Ptr<cv::aruco::CharucoBoard> board = make_charuco(spec);
  std::vector<std::vector<cv::Point2f>> marker_corners;
  std::vector<int> marker_ids;
  const cv::Ptr<cv::aruco::DetectorParameters> params = cv::aruco::DetectorParameters::create();
  cv::aruco::detectMarkers(gray, board->dictionary, marker_corners, marker_ids, params);
  if (marker_ids.empty()) return {};
  std::vector<cv::Point2f> corners;
  std::vector<int> ids;
  // Without camera parameters the corners are located from each marker's local homography,
  // which needs no prior calibration; interpolateCornersCharuco then refines them to
  // sub-pixel with cornerSubPix.
  cv::aruco::interpolateCornersCharuco(marker_corners, marker_ids, gray, board, corners, ids);
  if (static_cast<int>(ids.size()) < kMinCharucoCorners) return {};
  charuco_subpixel(gray, spec, corners);
  // Corners on one line of the board do not fix a homography, so they cannot seed
  // Zhang's method, nor constrain a pose.
  const int grid_cols = spec.cols - 1;
  std::set<int> rows, cols;
  for (int id : ids) {
    rows.insert(id / grid_cols);
    cols.insert(id % grid_cols);
  }
  if (rows.size() < 2 || cols.size() < 2) return {};
  BoardDetection d;
  d.image_points = corners;
  d.corner_ids = ids;
  for (int id : ids) d.object_points.push_back(board->chessboardCorners[id]);
  return d;
}

// The worst views first, for the message that says which to retake.
std::string worst_views(const CameraCalibrationResult& r, size_t count) {
  std::vector<const CalibratedView*> used;
  for (const CalibratedView& v : r.views) {
    if (v.used) used.push_back(&v);
  }
  std::sort(used.begin(), used.end(),
            [](const CalibratedView* a, const CalibratedView* b) { return a->rms_px > b->rms_px; });
  std::string out;
  for (size_t i = 0; i < std::min(count, used.size()); ++i) {
    out += (i ? ", " : "") + used[i]->name + " " + fixed(used[i]->rms_px, 2) + " px";
  }
  return out;
}

std::string join(const std::vector<std::string>& items) {
  std::string out;
  for (const std::string& s : items) out += (out.empty() ? "" : ", ") + s;
  return out;
}

// ---- import ---------------------------------------------------------------------------

std::string read_text(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw Error(path.string() + ": cannot read: no such file");
  // An intrinsics file is a few kilobytes; a larger one is the wrong file.
  if (fs::file_size(path, ec) > (1u << 20)) {
    throw Error(path.string() + ": too large for an intrinsics file");
  }
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  if (!in) throw Error(path.string() + ": cannot read it");
  return text.str();
}

// A matrix as both tools write it: OpenCV's !!opencv-matrix is a mapping with rows, cols,
// dt and data; ROS's is the same mapping without dt. Read by hand rather than with
// FileNode >> Mat so that both forms go through one path with one set of messages.
cv::Mat_<double> read_matrix(const std::string& where, const cv::FileNode& root, const char* key) {
  const cv::FileNode n = root[key];
  const auto fail = [&](const std::string& what) { throw Error(where + ": " + key + ": " + what); };
  if (n.empty() || n.isNone()) fail("missing key");
  if (!n.isMap()) fail("expected a matrix (a mapping with rows, cols and data)");
  const cv::FileNode r = n["rows"], c = n["cols"], data = n["data"];
  if (!r.isInt() || !c.isInt() || !data.isSeq()) {
    fail("expected a matrix (a mapping with integer rows and cols and a data list)");
  }
  const int rows = static_cast<int>(r), cols = static_cast<int>(c);
  if (rows <= 0 || cols <= 0 || rows > 16 || cols > 16 ||
      data.size() != static_cast<size_t>(rows) * static_cast<size_t>(cols)) {
    fail("rows × cols = " + std::to_string(rows) + " × " + std::to_string(cols) +
         " does not match the " + std::to_string(data.size()) + " data values");
  }
  cv::Mat_<double> m(rows, cols);
  for (int i = 0; i < rows * cols; ++i) {
    const cv::FileNode v = data[i];
    if (!v.isInt() && !v.isReal()) fail("data value " + std::to_string(i) + " is not a number");
    m(i / cols, i % cols) = static_cast<double>(v);
  }
  if (!cv::checkRange(m)) fail("expected finite numbers");
  return m;
}

int read_size(const std::string& where, const cv::FileNode& root, const char* key) {
  const cv::FileNode n = root[key];
  if (n.empty() || n.isNone()) throw Error(where + ": " + key + ": missing key");
  if (!n.isInt() || static_cast<int>(n) <= 0) {
    throw Error(where + ": " + key + ": expected an integer > 0");
  }
  return static_cast<int>(n);
}

}  // namespace

// ---- board specs ------------------------------------------------------------------------

std::vector<cv::Point3f> BoardSpec::corner_positions() const {
  std::vector<cv::Point3f> out;
  if (kind == BoardKind::kCheckerboard) {
    for (int r = 0; r < rows; ++r) {
      for (int c = 0; c < cols; ++c) {
        out.emplace_back(static_cast<float>(c * square_mm), static_cast<float>(r * square_mm), 0.f);
      }
    }
    return out;
  }
  // OpenCV's ChArUco corners sit where four squares meet, the first one square in from
  // the board's origin corner.
  for (int r = 1; r < rows; ++r) {
    for (int c = 1; c < cols; ++c) {
      out.emplace_back(static_cast<float>(c * square_mm), static_cast<float>(r * square_mm), 0.f);
    }
  }
  return out;
}

BoardSpec parse_board_spec(const std::string& text) {
  const std::vector<std::string> parts = split(text, ':');
  const std::string& kind = parts.front();
  const bool charuco = kind == "charuco";
  if (kind != "checkerboard" && !charuco) {
    throw Error("board \"" + text + "\": unknown board type \"" + kind + "\"; expected " +
                kCheckerboardForm + " or " + kCharucoForm);
  }
  const std::string form = charuco ? kCharucoForm : kCheckerboardForm;
  const auto fail = [&](const std::string& what) {
    throw Error("board \"" + text + "\": " + what + "; expected " + form);
  };
  const size_t expected_parts = charuco ? 5 : 3;
  if (parts.size() != expected_parts) {
    fail(std::to_string(parts.size() - 1) + " fields after the type instead of " +
         std::to_string(expected_parts - 1));
  }

  BoardSpec spec;
  spec.kind = charuco ? BoardKind::kCharuco : BoardKind::kCheckerboard;
  spec.text = text;
  const std::vector<std::string> size = split(parts[1], 'x');
  const std::optional<int> cols = size.size() == 2 ? parse_positive_int(size[0]) : std::nullopt;
  const std::optional<int> rows = size.size() == 2 ? parse_positive_int(size[1]) : std::nullopt;
  if (!cols || !rows) fail("size \"" + parts[1] + "\" is not COLSxROWS (two positive integers)");
  spec.cols = *cols;
  spec.rows = *rows;
  // findChessboardCorners needs more than two corners each way; a ChArUco board needs
  // three squares each way for its corners to span a plane.
  const int min_side = 3;
  if (spec.cols < min_side || spec.rows < min_side) {
    fail(std::string(charuco ? "squares" : "inner corners") + " " + parts[1] +
         ": at least 3 are needed each way");
  }
  const std::optional<double> square = parse_positive_number(parts[2]);
  if (!square) fail("square size \"" + parts[2] + "\" is not a number of millimetres > 0");
  spec.square_mm = *square;
  if (!charuco) return spec;

  const std::optional<double> marker = parse_positive_number(parts[3]);
  if (!marker) fail("marker size \"" + parts[3] + "\" is not a number of millimetres > 0");
  spec.marker_mm = *marker;
  if (!(spec.marker_mm < spec.square_mm)) {
    fail("the marker (" + parts[3] + " mm) must be smaller than the square (" + parts[2] +
         " mm), with a white margin around it");
  }
  spec.dictionary = parts[4];
  try {
    aruco_dictionary_id(spec.dictionary);
  } catch (const Error& e) {
    fail(e.what());
  }
  const int markers = spec.cols * spec.rows / 2;
  const int available =
      cv::aruco::getPredefinedDictionary(aruco_dictionary_id(spec.dictionary))->bytesList.rows;
  if (markers > available) {
    fail("a " + parts[1] + " board has " + std::to_string(markers) + " markers but " +
         spec.dictionary + " only " + std::to_string(available));
  }
  return spec;
}

// ---- detection and calibration ----------------------------------------------------------

std::optional<BoardDetection> detect_board(const cv::Mat& gray, const BoardSpec& spec) {
  if (gray.empty() || gray.type() != CV_8UC1) {
    throw Error("detect_board: expected an 8-bit single-channel image");
  }
  return spec.kind == BoardKind::kCheckerboard ? detect_checkerboard(gray, spec)
                                               : detect_charuco(gray, spec);
}

DetectedView detect_view(const CameraView& view, const BoardSpec& spec) {
  DetectedView d;
  d.name = view.name;
  d.detection = detect_board(view.gray, spec);
  if (!d.detection) {
    d.left_out_reason = spec.kind == BoardKind::kCheckerboard
                            ? "board not found"
                            : "board not found (fewer than " + std::to_string(kMinCharucoCorners) +
                                  " ChArUco corners, or all on one line)";
  }
  return d;
}

int CameraCalibrationResult::used_views() const {
  return static_cast<int>(
      std::count_if(views.begin(), views.end(), [](const CalibratedView& v) { return v.used; }));
}

std::vector<std::string> CameraCalibrationResult::left_out() const {
  std::vector<std::string> out;
  for (const CalibratedView& v : views) {
    if (!v.used) out.push_back(v.name + " (" + v.left_out_reason + ")");
  }
  return out;
}

CameraCalibrationResult calibrate_camera(const std::vector<DetectedView>& views,
                                         cv::Size image_size, const BoardSpec& spec,
                                         const CameraCalibrationOptions& options) {
  if (image_size.width <= 0 || image_size.height <= 0) {
    throw Error("calibrate camera: no image size (no views?)");
  }
  CameraCalibrationResult result;
  result.image_width = image_size.width;
  result.image_height = image_size.height;
  result.board = spec.text;
  std::vector<std::vector<cv::Point3f>> object_points;
  std::vector<std::vector<cv::Point2f>> image_points;
  for (const DetectedView& v : views) {
    CalibratedView cv_view;
    cv_view.name = v.name;
    cv_view.used = v.detection.has_value();
    cv_view.left_out_reason = v.left_out_reason;
    if (v.detection) {
      cv_view.image_points = v.detection->image_points;
      cv_view.object_points = v.detection->object_points;
      object_points.push_back(v.detection->object_points);
      image_points.push_back(v.detection->image_points);
    }
    result.views.push_back(std::move(cv_view));
  }

  const int usable = static_cast<int>(image_points.size());
  if (usable < options.min_views) {
    const std::vector<std::string> left_out = result.left_out();
    throw Error("calibrate camera: only " + std::to_string(usable) + " of " +
                std::to_string(views.size()) + " views show the board " + spec.text +
                ", at least " + std::to_string(options.min_views) + " are needed" +
                (left_out.empty() ? std::string() : " (left out: " + join(left_out) + ")") +
                ". Take more views with the whole board in the picture, tilted and placed in "
                "different parts of the image, check that the board spec matches the printed "
                "board, or lower --min-views.");
  }

  int flags = 0;
  cv::Mat K = cv::Mat::eye(3, 3, CV_64F);
  if (options.fix_aspect_ratio) {
    if (!(options.aspect_ratio > 0) || !std::isfinite(options.aspect_ratio)) {
      throw Error("calibrate camera: aspect ratio " + fixed(options.aspect_ratio, 4) +
                  " must be a number > 0");
    }
    flags |= cv::CALIB_FIX_ASPECT_RATIO;
    // Without CALIB_USE_INTRINSIC_GUESS OpenCV reads only the ratio fx/fy from K.
    K.at<double>(0, 0) = options.aspect_ratio;
  }
  if (options.zero_tangent_dist) flags |= cv::CALIB_ZERO_TANGENT_DIST;
  if (options.fix_principal_point) flags |= cv::CALIB_FIX_PRINCIPAL_POINT;
  cv::Mat dist = cv::Mat::zeros(1, 5, CV_64F);
  std::vector<cv::Mat> rvecs, tvecs;
  cv::Mat std_intrinsics, std_extrinsics, per_view;
  try {
    cv::calibrateCamera(
        object_points, image_points, image_size, K, dist, rvecs, tvecs, std_intrinsics,
        std_extrinsics, per_view, flags,
        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, DBL_EPSILON));
  } catch (const cv::Exception& e) {
    throw Error("calibrate camera: OpenCV could not calibrate from these views (" + e.err +
                "); take views with the board tilted in different directions, not all "
                "parallel to the image");
  }
  result.intrinsics = {K.at<double>(0, 0), K.at<double>(1, 1), K.at<double>(0, 2),
                       K.at<double>(1, 2), 0.0};
  result.distortion = {dist.at<double>(0), dist.at<double>(1), dist.at<double>(2),
                       dist.at<double>(3), dist.at<double>(4)};
  for (int i = 0; i < 9 && i < std_intrinsics.rows; ++i) {
    result.std_dev[i] = std_intrinsics.at<double>(i);
  }

  // Residuals recomputed here rather than taken from perViewErrors, so that the numbers
  // printed and the vectors drawn in the report are the same thing.
  double total_sq = 0;
  size_t total_n = 0;
  size_t k = 0;
  for (CalibratedView& v : result.views) {
    if (!v.used) continue;
    v.rvec = cv::Vec3d(rvecs[k].ptr<double>());
    v.tvec = cv::Vec3d(tvecs[k].ptr<double>());
    cv::projectPoints(v.object_points, v.rvec, v.tvec, K, dist, v.reprojected);
    double sq = 0;
    for (size_t i = 0; i < v.image_points.size(); ++i) {
      const cv::Point2f d = v.image_points[i] - v.reprojected[i];
      sq += d.dot(d);
    }
    v.rms_px = std::sqrt(sq / static_cast<double>(v.image_points.size()));
    total_sq += sq;
    total_n += v.image_points.size();
    ++k;
  }
  result.rms_px = std::sqrt(total_sq / static_cast<double>(total_n));

  if (!(result.rms_px <= options.max_rms_px)) {
    throw CalibrationRefused(
        "calibrate camera: the RMS reprojection error " + fixed(result.rms_px, 3) +
            " px is above the limit of " + fixed(options.max_rms_px, 3) +
            " px (worst views: " + worst_views(result, 3) +
            "). Leave out or retake the worst views (blurred, badly lit, or with a bent "
            "board), check the board spec and square size, or raise --max-rms.",
        result);
  }
  return result;
}

CameraCalibrationResult calibrate_camera(const std::vector<CameraView>& views, cv::Size image_size,
                                         const BoardSpec& spec,
                                         const CameraCalibrationOptions& options) {
  std::vector<DetectedView> detected;
  for (const CameraView& v : views) {
    if (v.gray.size() != image_size) {
      throw Error(v.name + ": the image is " + std::to_string(v.gray.cols) + "×" +
                  std::to_string(v.gray.rows) + ", the others " + std::to_string(image_size.width) +
                  "×" + std::to_string(image_size.height) +
                  "; all views must come from one camera at one resolution");
    }
    detected.push_back(detect_view(v, spec));
  }
  return calibrate_camera(detected, image_size, spec, options);
}

CalibrationReport camera_calibration_report(const CameraCalibrationResult& r, double max_rms_px,
                                            bool refused) {
  CalibrationReport report;
  report.title = "ostd calibrate camera   board " + r.board + "   " +
                 std::to_string(r.image_width) + "x" + std::to_string(r.image_height);
  report.image_size = cv::Size(r.image_width, r.image_height);
  report.rms_px = r.rms_px;
  report.limit_px = max_rms_px;
  report.refused = refused;
  for (const CalibratedView& v : r.views) {
    ReportView rv;
    rv.name = v.name;
    rv.used = v.used;
    rv.left_out_reason = v.left_out_reason;
    rv.error_px = v.rms_px;
    for (size_t i = 0; i < v.image_points.size() && i < v.reprojected.size(); ++i) {
      rv.points.push_back({v.image_points[i], v.image_points[i] - v.reprojected[i]});
    }
    report.views.push_back(std::move(rv));
  }
  const model::Intrinsics& k = r.intrinsics;
  const model::Distortion& d = r.distortion;
  report.notes.push_back("fx " + fixed(k.fx, 2) + "  fy " + fixed(k.fy, 2) + "  cx " +
                         fixed(k.cx, 2) + "  cy " + fixed(k.cy, 2) + "  (px)");
  report.notes.push_back("k1 " + fixed(d.k1, 5) + "  k2 " + fixed(d.k2, 5) + "  p1 " +
                         fixed(d.p1, 5) + "  p2 " + fixed(d.p2, 5) + "  k3 " + fixed(d.k3, 5));
  return report;
}

// ---- import -----------------------------------------------------------------------------

ImportedIntrinsics import_intrinsics(const fs::path& path) {
  const std::string where = path.string();
  std::string text = read_text(path);
  // ROS writes plain YAML, which cv::FileStorage reads once it carries OpenCV's %YAML:1.0
  // first line; an OpenCV file (YAML with that line, or XML) is read as it is.
  const bool opencv_header = text.rfind("%YAML", 0) == 0 || text.rfind("<?xml", 0) == 0;
  if (!opencv_header) text = "%YAML:1.0\n---\n" + text;
  // OpenCV's YAML parser recurses per nesting level: a calibration's limits first.
  if (text.rfind("<?xml", 0) != 0) check_yaml_limits(where, text);

  ImportedIntrinsics out;
  try {
    cv::FileStorage fs(text, cv::FileStorage::READ | cv::FileStorage::MEMORY);
    if (!fs.isOpened()) throw Error(where + ": not a YAML or XML file OpenCV can read");
    const cv::FileNode root = fs.root();
    if (!root.isMap()) throw Error(where + ": expected a mapping of keys at the top level");
    const cv::FileNode model = root["distortion_model"];
    const bool ros = !model.empty() && !model.isNone();
    out.format = ros ? "ROS camera_info" : "OpenCV";
    if (ros) {
      const std::string name = model.isString() ? model.string() : std::string();
      // ROS's plumb_bob is exactly OpenCV's k1 k2 p1 p2 k3; the other models
      // (rational_polynomial, equidistant) mean something this camera model cannot hold.
      if (name != "plumb_bob") {
        throw Error(where + ": distortion_model: \"" + name +
                    "\" is not supported; expected plumb_bob (k1 k2 p1 p2 k3)");
      }
    }
    out.image_width = read_size(where, root, "image_width");
    out.image_height = read_size(where, root, "image_height");
    const cv::Mat_<double> K = read_matrix(where, root, "camera_matrix");
    if (K.rows != 3 || K.cols != 3) {
      throw Error(where + ": camera_matrix: expected 3 × 3, got " + std::to_string(K.rows) + " × " +
                  std::to_string(K.cols));
    }
    if (K(1, 0) != 0 || K(2, 0) != 0 || K(2, 1) != 0 || K(2, 2) != 1 || !(K(0, 0) > 0) ||
        !(K(1, 1) > 0)) {
      throw Error(where + ": camera_matrix: expected [fx skew cx; 0 fy cy; 0 0 1] with fx, fy > 0");
    }
    out.intrinsics = {K(0, 0), K(1, 1), K(0, 2), K(1, 2), K(0, 1)};

    const cv::Mat_<double> D = read_matrix(where, root, "distortion_coefficients");
    const int n = static_cast<int>(D.total());
    if ((D.rows != 1 && D.cols != 1) || n < 4) {
      throw Error(where +
                  ": distortion_coefficients: expected a row or column of 4 or 5 "
                  "numbers (k1 k2 p1 p2 [k3]), got " +
                  std::to_string(D.rows) + " × " + std::to_string(D.cols));
    }
    for (int i = 5; i < n; ++i) {
      if (D(i) != 0.0) {
        throw Error(where + ": distortion_coefficients: coefficient " + std::to_string(i + 1) +
                    " of " + std::to_string(n) +
                    " is not zero; ostd's lens model has the five k1 k2 p1 p2 k3 (recalibrate "
                    "with the rational and thin-prism terms off)");
      }
    }
    out.distortion = {D(0), D(1), D(2), D(3), n > 4 ? D(4) : 0.0};
  } catch (const cv::Exception& e) {
    throw Error(where + ": not a readable YAML or XML file (" + e.err + ")");
  }
  return out;
}

}  // namespace ostd::calibration
