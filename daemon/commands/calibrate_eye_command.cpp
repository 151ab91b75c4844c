#include "daemon/commands/calibrate_eye_command.hpp"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <iostream>
#include <memory>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <Eigen/Geometry>

#include "daemon/calibration/calibration_file.hpp"
#include "daemon/calibration/calibration_report.hpp"
#include "daemon/calibration/calibration_store.hpp"
#include "daemon/calibration/eye_calibration_views.hpp"
#include "daemon/common/error.hpp"
#include "daemon/model/camera.hpp"
#include "daemon/model/eye_camera_solver.hpp"
#include "daemon/model/transform.hpp"
#include "daemon/tracking/marker_tracker.hpp"

namespace ostd::commands {
namespace {

namespace fs = std::filesystem;

struct Args {
  std::string camera_images, eye_images, camera_calib, eye_calib;
  std::string board, marker;
  std::vector<double> display_edge_px;
  std::string out, report;
};

std::string fixed(double v, int decimals) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(decimals) << v;
  return out.str();
}

void print_transform(std::ostream& out, const Eigen::Matrix4d& T) {
  for (int r = 0; r < 4; ++r) {
    out << "  [";
    for (int c = 0; c < 4; ++c) out << std::setw(12) << fixed(T(r, c), c < 3 ? 6 : 3);
    out << " ]\n";
  }
}

calibration::EyeCalibrationTarget parse_target(const Args& a, std::string& method) {
  if (!a.board.empty()) {
    method = "eye-camera-checkerboard";
    return calibration::parse_checkerboard_spec(a.board);
  }
  const calibration::MarkerSpec spec = calibration::parse_marker_spec(a.marker);
  calibration::MarkerTarget marker;
  try {
    marker.dictionary = tracking::dictionary_by_name(spec.dictionary);
  } catch (const Error&) {
    throw Error("--marker \"" + a.marker + "\": \"" + spec.dictionary +
                "\" is not an OpenCV ArUco predefined dictionary (e.g. DICT_4X4_50)");
  }
  marker.id = spec.id;
  marker.size_mm = spec.size_mm;
  method = "eye-camera-marker";
  return marker;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// How well the result predicts each eye view from the camera's: the target's corners
// where T_eye_cam · T_cam_marker puts them on the eye image, against where the eye camera
// found them. This is the residual the report draws.
calibration::CalibrationReport make_report(const Args& a,
                                           const calibration::EyeCalibrationViews& views,
                                           const calibration::EyeCalibrationTarget& target,
                                           const model::Calibration& eye,
                                           const model::EyeCameraEstimate& estimate) {
  calibration::CalibrationReport report;
  report.title = "ostd calibrate eye  " + (a.board.empty() ? a.marker : a.board);
  report.image_size = cv::Size(eye.image_width, eye.image_height);
  std::vector<Eigen::Vector3d> object;
  if (const auto* m = std::get_if<calibration::MarkerTarget>(&target)) {
    const double h = m->size_mm / 2.0;
    object = {{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
  } else {
    const auto& b = std::get<calibration::CheckerboardTarget>(target);
    for (int r = 0; r < b.rows; ++r) {
      for (int c = 0; c < b.cols; ++c) {
        object.emplace_back((c - 0.5 * (b.cols - 1)) * b.square_mm,
                            (r - 0.5 * (b.rows - 1)) * b.square_mm, 0.0);
      }
    }
  }
  double sum = 0.0;
  std::size_t count = 0, usable = 0;
  for (const calibration::ViewPair& p : views.pairs) {
    calibration::ReportView v;
    v.name = p.name;
    if (!p.usable()) {
      v.used = false;
      v.left_out_reason = !p.camera.found ? "camera: " + p.camera.problem : "eye: " + p.eye.problem;
      report.views.push_back(v);
      continue;
    }
    const bool rejected = estimate.rejected[usable++];
    const Eigen::Matrix4d T_eye_marker = estimate.T_eye_cam * p.camera.T_camera_target;
    double view_sum = 0.0;
    for (std::size_t i = 0; i < object.size() && i < p.eye.corners_px.size(); ++i) {
      const Eigen::Vector2d predicted =
          model::project(eye.camera, eye.distortion, T_eye_marker, object[i]);
      const Eigen::Vector2d measured = p.eye.corners_px[i];
      const Eigen::Vector2d r = measured - predicted;
      v.points.push_back(
          {cv::Point2f(static_cast<float>(measured.x()), static_cast<float>(measured.y())),
           cv::Point2f(static_cast<float>(r.x()), static_cast<float>(r.y()))});
      view_sum += r.squaredNorm();
    }
    v.error_px =
        v.points.empty() ? 0.0 : std::sqrt(view_sum / static_cast<double>(v.points.size()));
    if (rejected) {
      v.used = false;
      v.left_out_reason = "rejected as an outlier";
    } else {
      sum += view_sum;
      count += v.points.size();
    }
    report.views.push_back(v);
  }
  report.rms_px = count == 0 ? 0.0 : std::sqrt(sum / static_cast<double>(count));
  report.residual_scale = 10.0;
  report.notes.push_back("residual: eye corners found - predicted by T_eye_cam * T_cam_marker");
  return report;
}

int run(const Args& a) {
  std::string method;
  const calibration::EyeCalibrationTarget target = parse_target(a, method);
  const model::Calibration camera = calibration::load_calibration(a.camera_calib);
  const model::Calibration eye = calibration::load_calibration(a.eye_calib);
  const calibration::EyeCalibrationViews views =
      calibration::measure_view_pairs(a.camera_images, a.eye_images, target, camera, eye);

  std::cout << "ostd calibrate eye: " << views.pairs.size() << " pairs of views";
  if (!views.unmatched.empty())
    std::cout << ", " << views.unmatched.size() << " images without a partner";
  std::cout << "\n";
  for (const fs::path& p : views.unmatched) std::cout << "  no partner: " << p.string() << "\n";

  const std::vector<model::EyeCameraPair> pairs = views.usable_pairs();
  if (pairs.empty()) {
    for (const calibration::ViewPair& p : views.pairs) {
      std::cout << "  " << p.name << ": camera " << (p.camera.found ? "ok" : p.camera.problem)
                << ", eye " << (p.eye.found ? "ok" : p.eye.problem) << "\n";
    }
    throw Error("no pair has the target in both views: check --board/--marker and the folders");
  }
  const model::EyeCameraEstimate e = model::solve_eye_camera(pairs);

  // W_eu varies with the target's distance from the eye as 1/Z; each pair's width is
  // brought to the pairs' median distance so that the widths average to that of one
  // placement, the one W_ou must be measured at.
  std::vector<double> depths, widths;
  for (const calibration::ViewPair& p : views.pairs) {
    if (p.usable()) depths.push_back(p.eye.T_camera_target(2, 3));
  }
  const double working_distance = median(depths);
  std::size_t k = 0;
  for (const calibration::ViewPair& p : views.pairs) {
    if (p.usable()) widths.push_back(p.eye.edge_px * depths[k++] / working_distance);
  }
  const model::ScaleEstimate scale = model::estimate_scale_factor(widths, a.display_edge_px);

  std::cout << "  pair              camera px   eye px    W_eu px   rot dev °  trans dev mm\n";
  std::size_t u = 0;
  for (const calibration::ViewPair& p : views.pairs) {
    std::cout << "  " << std::left << std::setw(16) << p.name << std::right;
    if (!p.usable()) {
      std::cout << "  left out: "
                << (!p.camera.found ? "camera: " + p.camera.problem : "eye: " + p.eye.problem)
                << "\n";
      continue;
    }
    std::cout << std::setw(11) << fixed(p.camera.reprojection_rms_px, 3) << std::setw(9)
              << fixed(p.eye.reprojection_rms_px, 3) << std::setw(11) << fixed(widths[u], 2)
              << std::setw(12) << fixed(e.rotation_deviation_deg[u], 3) << std::setw(14)
              << fixed(e.translation_deviation_mm[u], 2)
              << (e.rejected[u] ? "  rejected (outlier)" : "") << "\n";
    ++u;
  }
  const Eigen::AngleAxisd aa(Eigen::Matrix3d(e.T_eye_cam.topLeftCorner<3, 3>()));
  std::cout << "T_eye_cam (eye <- tracking camera, mm), Eq. 6-7 over " << e.inliers << " of "
            << pairs.size() << " pairs (" << e.rejected_pairs.size() << " rejected):\n";
  print_transform(std::cout, e.T_eye_cam);
  std::cout << "  rotation " << fixed(aa.angle() * 180.0 / std::numbers::pi, 3) << " deg about ("
            << fixed(aa.axis().x(), 3) << ", " << fixed(aa.axis().y(), 3) << ", "
            << fixed(aa.axis().z(), 3) << ")\n";
  std::cout << "spread over the kept pairs: rotation " << fixed(e.rotation_rms_deg, 3)
            << " deg RMS, translation " << fixed(e.translation_rms_mm, 2) << " mm RMS\n";
  std::cout << "scale factor (Eq. 8) " << fixed(scale.scale_factor, 5) << " = W_eu "
            << fixed(scale.w_eu_px.value, 3) << " px (+/- " << fixed(scale.w_eu_px.spread, 3)
            << ", " << scale.w_eu_px.inliers << " of " << widths.size() << " pairs, at "
            << fixed(working_distance, 1) << " mm from the eye) / W_ou "
            << fixed(scale.w_ou_px.value, 3) << " px (" << scale.w_ou_px.inliers << " of "
            << a.display_edge_px.size() << " values)\n";

  const model::Calibration result =
      model::make_eye_calibration(camera, e.T_eye_cam, scale.scale_factor);
  calibration::commit_calibration(a.out, result, method);
  std::cout << "wrote " << a.out << " (intrinsics, distortion and display size from "
            << a.camera_calib << ")\n";
  if (!a.report.empty()) {
    calibration::write_report_png(a.report, make_report(a, views, target, eye, e));
    std::cout << "wrote the report " << a.report << "\n";
  }
  std::cout << std::flush;
  return 0;
}

}  // namespace

void add_calibrate_eye_command(CLI::App& calibrate, int& status) {
  // The options' storage must outlive this function: the callback owns it.
  auto args = std::make_shared<Args>();
  CLI::App* sub = calibrate.add_subcommand(
      "eye",
      "Calibrate eye <- camera (Eq. 6-7) and the scale factor (Eq. 8) from pairs of "
      "simultaneous views by the tracking camera and the virtual-eye camera");
  sub->add_option("--camera-images", args->camera_images,
                  "Folder of the tracking camera's views (.png, .jpg, .jpeg)")
      ->required();
  sub->add_option("--eye-images", args->eye_images,
                  "Folder of the virtual-eye camera's views, each named like its partner in "
                  "--camera-images (same file name stem)")
      ->required();
  sub->add_option("--camera-calib", args->camera_calib,
                  "Calibration file of the tracking camera (intrinsics, distortion, image "
                  "size); its display size is carried into --out")
      ->required();
  sub->add_option("--eye-calib", args->eye_calib,
                  "Calibration file of the virtual-eye camera (its intrinsics, distortion, "
                  "image size)")
      ->required();
  CLI::Option* board = sub->add_option(
      "--board", args->board,
      "Target: checkerboard:COLSxROWS:SQUARE_MM (inner corners, COLS != ROWS), e.g. "
      "checkerboard:9x6:25");
  CLI::Option* marker = sub->add_option(
      "--marker", args->marker,
      "Target: the square marker DICT:ID:SIZE_MM (black side), e.g. DICT_4X4_50:0:50");
  board->excludes(marker);
  sub->add_option("--display-edge-px", args->display_edge_px,
                  "W_ou of Eq. 8: the length in microdisplay pixels of the target edge (the "
                  "marker's side; for a board its corner row, first to last corner) as the "
                  "OSTD screen must draw it to cover that edge seen by the virtual eye, with "
                  "the target at the views' working distance (printed). Several values are "
                  "averaged robustly")
      ->required()
      ->expected(1, 1000)
      ->check(CLI::PositiveNumber);
  sub->add_option("--out", args->out, "Calibration file to write (replaced atomically)")
      ->required();
  sub->add_option("--report", args->report,
                  "Also write a PNG: the eye's corners and their residuals against the "
                  "calibration's prediction from the tracking camera, per pair");

  sub->callback([args, &status] {
    if (args->board.empty() == args->marker.empty()) {
      throw CLI::ValidationError("--board/--marker",
                                 "give exactly one target, --board or --marker");
    }
    try {
      status = run(*args);
      return;
    } catch (const std::exception& e) {
      std::cerr << "ostd calibrate eye: " << e.what() << std::endl;
    }
    status = 1;
  });
}

}  // namespace ostd::commands
