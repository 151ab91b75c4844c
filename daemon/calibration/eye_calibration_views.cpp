#include "daemon/calibration/eye_calibration_views.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <map>
#include <string_view>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/calibration/camera_calibration.hpp"
#include "daemon/common/error.hpp"
#include "daemon/model/transform.hpp"

namespace ostd::calibration {
namespace fs = std::filesystem;
namespace {

// A pose solved from sub-pixel corners reprojects within a few tenths of a pixel; beyond
// this the detection or the solver went wrong and the view would only spoil the average.
constexpr double kMaxReprojectionPx = 2.0;

bool parse_int(std::string_view s, int& out) {
  const auto [end, err] = std::from_chars(s.data(), s.data() + s.size(), out);
  return !s.empty() && err == std::errc() && end == s.data() + s.size();
}

bool parse_double(std::string_view s, double& out) {
  const auto [end, err] = std::from_chars(s.data(), s.data() + s.size(), out);
  return !s.empty() && err == std::errc() && end == s.data() + s.size() && std::isfinite(out);
}

// Pixels → normalised undistorted coordinates: the skew is taken out first (OpenCV's
// undistortion reads fx, fy, cx, cy only), then the lens model inverted with K = I.
std::vector<cv::Point2d> normalise(const std::vector<cv::Point2f>& pixels,
                                   const model::Intrinsics& k, const model::Distortion& d) {
  std::vector<cv::Point2d> distorted;
  distorted.reserve(pixels.size());
  for (const cv::Point2f& p : pixels) {
    const double y = (p.y - k.cy) / k.fy;
    distorted.emplace_back((p.x - k.cx - k.skew * y) / k.fx, y);
  }
  std::vector<cv::Point2d> normalised;
  if (d.is_zero()) return distorted;
  cv::undistortPoints(distorted, normalised, cv::Matx33d::eye(),
                      cv::Matx<double, 1, 5>(d.k1, d.k2, d.p1, d.p2, d.k3));
  return normalised;
}

// Normalised coordinates → ideal pinhole pixels of the same camera.
Eigen::Vector2d ideal_pixel(const cv::Point2d& n, const model::Intrinsics& k) {
  return {k.fx * n.x + k.skew * n.y + k.cx, k.fy * n.y + k.cy};
}

Eigen::Matrix4d to_transform(const cv::Vec3d& rvec, const cv::Vec3d& tvec) {
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  Eigen::Matrix3d Re;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) Re(r, c) = R(r, c);
  }
  return model::make_rigid(Re, Eigen::Vector3d(tvec[0], tvec[1], tvec[2]));
}

double reprojection_rms(const Eigen::Matrix4d& T, const std::vector<cv::Point3d>& object,
                        const std::vector<cv::Point2f>& image, const model::Intrinsics& k,
                        const model::Distortion& d) {
  double sum = 0.0;
  for (std::size_t i = 0; i < object.size(); ++i) {
    const Eigen::Vector2d p =
        model::project(k, d, T, Eigen::Vector3d(object[i].x, object[i].y, object[i].z));
    sum += (p - Eigen::Vector2d(image[i].x, image[i].y)).squaredNorm();
  }
  return std::sqrt(sum / static_cast<double>(object.size()));  // NaN for a point behind
}

// Solves the pose from normalised points; of several solutions (the planar ambiguity)
// the one that reprojects best in pixels.
void solve_pose(const std::vector<cv::Point3d>& object, const std::vector<cv::Point2f>& image,
                const model::Intrinsics& k, const model::Distortion& d, int method,
                TargetView& view) {
  const std::vector<cv::Point2d> normalised = normalise(image, k, d);
  std::vector<cv::Mat> rvecs, tvecs;
  cv::solvePnPGeneric(object, normalised, cv::Matx33d::eye(), cv::noArray(), rvecs, tvecs, false,
                      static_cast<cv::SolvePnPMethod>(method));
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < rvecs.size(); ++i) {
    cv::Vec3d rvec(rvecs[i]), tvec(tvecs[i]);
    // IPPE is exact for the model but not a least-squares fit; a few LM steps on the
    // normalised points make it one (for the four marker corners it changes nothing).
    if (object.size() > 4) {
      cv::solvePnPRefineLM(object, normalised, cv::Matx33d::eye(), cv::noArray(), rvec, tvec);
    }
    const Eigen::Matrix4d T = to_transform(rvec, tvec);
    const double error = reprojection_rms(T, object, image, k, d);
    if (error < best) {
      best = error;
      view.T_camera_target = T;
    }
  }
  view.reprojection_rms_px = best;
  if (!(best <= kMaxReprojectionPx)) {
    view.problem = "the target's pose does not fit its corners (reprojection " +
                   std::to_string(best) + " px RMS, at most 2 px expected)";
    return;
  }
  view.found = true;
}

TargetView measure_marker(const cv::Mat& gray, const MarkerTarget& marker,
                          const model::Intrinsics& k, const model::Distortion& d) {
  TargetView view;
  cv::Ptr<cv::aruco::DetectorParameters> parameters = cv::aruco::DetectorParameters::create();
  // Sub-pixel corners: whole-pixel corners would cost ~0.8 mm of pose per pixel at 400 mm.
  parameters->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  cv::aruco::detectMarkers(gray, marker.dictionary, corners, ids, parameters);
  const auto it = std::find(ids.begin(), ids.end(), marker.id);
  if (it == ids.end()) {
    view.problem = "marker " + std::to_string(marker.id) + " not found";
    return view;
  }
  const std::vector<cv::Point2f>& image = corners[static_cast<std::size_t>(it - ids.begin())];
  const double h = marker.size_mm / 2.0;
  // ArUco's corner order, which SOLVEPNP_IPPE_SQUARE requires.
  const std::vector<cv::Point3d> object = {{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
  for (const cv::Point2f& p : image) view.corners_px.emplace_back(p.x, p.y);
  solve_pose(object, image, k, d, cv::SOLVEPNP_IPPE_SQUARE, view);
  const std::vector<cv::Point2d> n = normalise(image, k, d);
  double edges = 0.0;
  for (std::size_t i = 0; i < 4; ++i)
    edges += (ideal_pixel(n[i], k) - ideal_pixel(n[(i + 1) % 4], k)).norm();
  view.edge_px = edges / 4.0;
  return view;
}

TargetView measure_board(const cv::Mat& gray, const CheckerboardTarget& board,
                         const model::Intrinsics& k, const model::Distortion& d) {
  TargetView view;
  const cv::Size size(board.cols, board.rows);
  std::vector<cv::Point2f> image;
  if (!cv::findChessboardCorners(gray, size, image,
                                 cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) {
    view.problem = "checkerboard " + std::to_string(board.cols) + "x" + std::to_string(board.rows) +
                   " not found";
    return view;
  }
  cv::cornerSubPix(gray, image, cv::Size(5, 5), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 50, 1e-3));
  // The detector may start from either end of the grid; the end nearer the image's
  // top-left is taken as the first corner, so both cameras number the corners alike.
  const cv::Point2f& first = image.front();
  const cv::Point2f& last = image.back();
  if (first.x + first.y > last.x + last.y) std::reverse(image.begin(), image.end());

  std::vector<cv::Point3d> object;
  for (int r = 0; r < board.rows; ++r) {
    for (int c = 0; c < board.cols; ++c) {
      object.emplace_back((c - 0.5 * (board.cols - 1)) * board.square_mm,
                          (r - 0.5 * (board.rows - 1)) * board.square_mm, 0.0);
    }
  }
  for (const cv::Point2f& p : image) view.corners_px.emplace_back(p.x, p.y);
  solve_pose(object, image, k, d, cv::SOLVEPNP_IPPE, view);
  const std::vector<cv::Point2d> n = normalise(image, k, d);
  const std::size_t cols = static_cast<std::size_t>(board.cols);
  const double top = (ideal_pixel(n[cols - 1], k) - ideal_pixel(n[0], k)).norm();
  const double bottom =
      (ideal_pixel(n[n.size() - 1], k) - ideal_pixel(n[n.size() - cols], k)).norm();
  view.edge_px = 0.5 * (top + bottom);
  return view;
}

bool is_image(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg";
}

std::map<std::string, fs::path> images_by_stem(const fs::path& dir, const char* what) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) throw Error(dir.string() + ": " + what + " folder: no such folder");
  if (!fs::is_directory(dir, ec)) throw Error(dir.string() + ": " + what + " folder: not a folder");
  std::map<std::string, fs::path> out;
  for (const fs::directory_entry& e : fs::directory_iterator(dir)) {
    if (e.is_regular_file() && is_image(e.path())) out[e.path().stem().string()] = e.path();
  }
  return out;
}

TargetView measure_file(const fs::path& file, const EyeCalibrationTarget& target,
                        const model::Calibration& calibration) {
  const cv::Mat gray = cv::imread(file.string(), cv::IMREAD_GRAYSCALE);
  TargetView view;
  if (gray.empty()) {
    view.problem = "cannot decode the image";
    return view;
  }
  if (gray.cols != calibration.image_width || gray.rows != calibration.image_height) {
    view.problem = "the image is " + std::to_string(gray.cols) + "x" + std::to_string(gray.rows) +
                   ", its calibration is for " + std::to_string(calibration.image_width) + "x" +
                   std::to_string(calibration.image_height);
    return view;
  }
  return measure_target(gray, target, calibration.camera, calibration.distortion);
}

}  // namespace

CheckerboardTarget parse_checkerboard_spec(const std::string& spec) {
  // The board syntax is calibrate camera's; what calibrate eye adds is that the board
  // must be a checkerboard whose orientation is defined up to a half turn.
  const BoardSpec board = parse_board_spec(spec);
  const std::string expected =
      "; expected checkerboard:COLSxROWS:SQUARE_MM with COLS ≠ ROWS inner corners, e.g. "
      "checkerboard:9x6:25";
  if (board.kind != BoardKind::kCheckerboard) {
    throw Error("board \"" + spec + "\": calibrate eye takes a checkerboard" + expected);
  }
  if (board.cols == board.rows) {
    throw Error("board \"" + spec + "\": a square corner grid looks the same turned by a " +
                "quarter turn" + expected);
  }
  return {board.cols, board.rows, board.square_mm};
}

MarkerSpec parse_marker_spec(const std::string& spec) {
  const std::string expected =
      "expected DICT:ID:SIZE_MM, an ArUco dictionary, the marker id (≥ 0) and its black "
      "square's side in mm (> 0), e.g. DICT_4X4_50:0:50";
  const std::size_t a = spec.find(':');
  const std::size_t b = a == std::string::npos ? a : spec.find(':', a + 1);
  MarkerSpec m;
  const std::string_view s(spec);
  if (b == std::string::npos || a == 0 || !parse_int(s.substr(a + 1, b - a - 1), m.id) ||
      !parse_double(s.substr(b + 1), m.size_mm) || m.id < 0 || !(m.size_mm > 0.0)) {
    throw Error("--marker \"" + spec + "\": " + expected);
  }
  m.dictionary = spec.substr(0, a);
  return m;
}

double target_edge_mm(const EyeCalibrationTarget& target) {
  if (const auto* m = std::get_if<MarkerTarget>(&target)) return m->size_mm;
  const auto& b = std::get<CheckerboardTarget>(target);
  return (b.cols - 1) * b.square_mm;
}

TargetView measure_target(const cv::Mat& gray, const EyeCalibrationTarget& target,
                          const model::Intrinsics& intrinsics,
                          const model::Distortion& distortion) {
  if (gray.empty() || gray.type() != CV_8UC1)
    throw Error("measure_target: expected a CV_8UC1 image");
  if (const auto* m = std::get_if<MarkerTarget>(&target)) {
    if (!m->dictionary) throw Error("measure_target: the marker target has no dictionary");
    return measure_marker(gray, *m, intrinsics, distortion);
  }
  return measure_board(gray, std::get<CheckerboardTarget>(target), intrinsics, distortion);
}

std::vector<model::EyeCameraPair> EyeCalibrationViews::usable_pairs() const {
  std::vector<model::EyeCameraPair> out;
  for (const ViewPair& p : pairs) {
    if (p.usable()) out.push_back({p.eye.T_camera_target, p.camera.T_camera_target});
  }
  return out;
}

std::vector<double> EyeCalibrationViews::eye_edge_widths_px() const {
  std::vector<double> out;
  for (const ViewPair& p : pairs) {
    if (p.usable()) out.push_back(p.eye.edge_px);
  }
  return out;
}

EyeCalibrationViews measure_view_pairs(const fs::path& camera_dir, const fs::path& eye_dir,
                                       const EyeCalibrationTarget& target,
                                       const model::Calibration& camera_calibration,
                                       const model::Calibration& eye_calibration) {
  const std::map<std::string, fs::path> camera = images_by_stem(camera_dir, "tracking-camera");
  const std::map<std::string, fs::path> eye = images_by_stem(eye_dir, "virtual-eye");
  EyeCalibrationViews out;
  for (const auto& [stem, path] : camera) {
    const auto partner = eye.find(stem);
    if (partner == eye.end()) {
      out.unmatched.push_back(path);
      continue;
    }
    ViewPair pair;
    pair.name = stem;
    pair.camera_image = path;
    pair.eye_image = partner->second;
    pair.camera = measure_file(path, target, camera_calibration);
    pair.eye = measure_file(partner->second, target, eye_calibration);
    out.pairs.push_back(std::move(pair));
  }
  for (const auto& [stem, path] : eye) {
    if (!camera.contains(stem)) out.unmatched.push_back(path);
  }
  if (out.pairs.empty()) {
    throw Error(camera_dir.string() + " and " + eye_dir.string() +
                ": no image (PNG or JPEG) has a partner of the same name in the other folder (" +
                std::to_string(camera.size()) + " and " + std::to_string(eye.size()) +
                " images): each pair of simultaneous views must share its file name");
  }
  return out;
}

}  // namespace ostd::calibration
