#include "daemon/commands/calibrate_spaam_command.hpp"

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
#include "daemon/calibration/spaam_points.hpp"
#include "daemon/common/error.hpp"
#include "daemon/model/spaam_solver.hpp"
#include "daemon/runtime/session.hpp"

namespace ostd::commands {
namespace {

struct Args {
  std::string points, out, base, report;
  std::string config;
};

std::string fixed(double v, int decimals) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(decimals) << v;
  return out.str();
}

template <int Rows, int Cols>
void print_matrix(std::ostream& out, const Eigen::Matrix<double, Rows, Cols>& m, int decimals) {
  for (int r = 0; r < Rows; ++r) {
    out << "  [";
    for (int c = 0; c < Cols; ++c) out << std::setw(14) << fixed(m(r, c), decimals);
    out << " ]\n";
  }
}

calibration::CalibrationReport make_report(const Args& a, const model::Calibration& c,
                                           const std::vector<model::SpaamCorrespondence>& points,
                                           const model::SpaamResult& r) {
  calibration::CalibrationReport report;
  report.title = "ostd calibrate spaam  " + a.points;
  report.image_size = cv::Size(c.display_width, c.display_height);
  for (std::size_t i = 0; i < points.size(); ++i) {
    calibration::ReportView v;
    v.name = "alignment " + std::to_string(i + 1);
    v.error_px = r.residual_norm_px[i];
    // The report draws measured − predicted; the solver's residual is the opposite.
    const Eigen::Vector2d measured = points[i].display_px;
    v.points.push_back(
        {cv::Point2f(static_cast<float>(measured.x()), static_cast<float>(measured.y())),
         cv::Point2f(static_cast<float>(-r.residual_px[i].x()),
                     static_cast<float>(-r.residual_px[i].y()))});
    report.views.push_back(v);
  }
  report.rms_px = r.rms_px;
  report.residual_scale = 10.0;
  report.notes.push_back("display pixels; residual: crosshair - projection of the aligned point");
  report.notes.push_back("RMS " + fixed(r.rms_px, 2) + " px = " + fixed(r.rms_mm, 2) + " mm at " +
                         fixed(r.working_distance_mm, 0) + " mm");
  return report;
}

int run(const Args& a) {
  const std::vector<model::SpaamCorrespondence> points = calibration::read_spaam_points(a.points);
  // The base is read before solving, so that a wrong --base or config fails first.
  const std::string base =
      !a.base.empty() ? a.base
                      : runtime::load_config(a.config.empty() ? runtime::default_config_path()
                                                              : std::filesystem::path(a.config))
                            .calibration_file.string();
  model::Calibration c = calibration::load_calibration(base);
  model::SpaamResult r;
  try {
    r = model::solve_spaam(points);
  } catch (const Error& e) {
    throw Error(a.points + ": " + e.what());
  }

  std::cout << "ostd calibrate spaam: " << points.size() << " alignments from " << a.points << "\n";
  std::cout << "  alignment   x_mm      y_mm      z_mm     u_px     v_px   residual px   mm\n";
  for (std::size_t i = 0; i < points.size(); ++i) {
    const model::SpaamCorrespondence& p = points[i];
    std::cout << "  " << std::setw(9) << i + 1 << std::setw(9) << fixed(p.p_cam_mm.x(), 1)
              << std::setw(10) << fixed(p.p_cam_mm.y(), 1) << std::setw(10)
              << fixed(p.p_cam_mm.z(), 1) << std::setw(9) << fixed(p.display_px.x(), 1)
              << std::setw(9) << fixed(p.display_px.y(), 1) << std::setw(14)
              << fixed(r.residual_norm_px[i], 2) << std::setw(7) << fixed(r.residual_mm[i], 2)
              << "\n";
  }
  std::cout << "P_display_cam (display px <- tracking camera mm):\n";
  print_matrix(std::cout, r.P_display_cam, 6);
  std::cout << "K_d (display intrinsics as the eye sees the display)"
            << (r.mirrored ? ", mirrored left-right" : "") << ":\n";
  print_matrix(std::cout, r.K_display, 3);
  const Eigen::AngleAxisd aa(Eigen::Matrix3d(r.T_eye_cam.topLeftCorner<3, 3>()));
  std::cout << "T_eye_cam (eye <- tracking camera, mm), from P:\n";
  print_matrix(std::cout, r.T_eye_cam, 4);
  std::cout << "  rotation " << fixed(aa.angle() * 180.0 / std::numbers::pi, 3) << " deg\n";
  std::cout << "residuals: RMS " << fixed(r.rms_px, 3) << " px (DLT alone "
            << fixed(r.dlt_rms_px, 3) << "), max " << fixed(r.max_px, 3)
            << " px; at the working distance " << fixed(r.working_distance_mm, 1) << " mm: RMS "
            << fixed(r.rms_mm, 3) << " mm, max " << fixed(r.max_mm, 3) << " mm\n";

  c.P_display_cam = r.P_display_cam;
  calibration::commit_calibration(a.out, c, "spaam", r.rms_px);
  std::cout << "wrote " << a.out << " (the rest from " << base << ")\n";
  if (!a.report.empty()) {
    calibration::write_report_png(a.report, make_report(a, c, points, r));
    std::cout << "wrote the report " << a.report << "\n";
  }
  std::cout << std::flush;
  return 0;
}

}  // namespace

void add_calibrate_spaam_command(CLI::App& calibrate, int& status) {
  auto args = std::make_shared<Args>();
  CLI::App* sub = calibrate.add_subcommand(
      "spaam",
      "Calibrate the display projection for a human eye from SPAAM alignments (normalised "
      "DLT + Levenberg-Marquardt); it replaces K_c M' of Eq. 11");
  sub->add_option("--points", args->points,
                  "CSV of alignments with the header x_mm,y_mm,z_mm,u_px,v_px: the aligned "
                  "point in tracking-camera coordinates (mm) and the crosshair's display pixel")
      ->required();
  sub->add_option("--out", args->out,
                  "Calibration file to write (replaced atomically): the base with "
                  "display_projection set")
      ->required();
  CLI::Option* base = sub->add_option(
      "--base", args->base,
      "Calibration whose camera, display size and the rest are kept; default: the one "
      "the configuration names");
  sub->add_option("--config", args->config,
                  "Configuration whose calibration is the default base (default: "
                  "/etc/ostd/ostd.toml when installed, else config/ostd.toml)")
      ->excludes(base);
  sub->add_option("--report", args->report,
                  "Also write a PNG of the alignments and their residuals on the display");

  sub->callback([args, &status] {
    try {
      status = run(*args);
      return;
    } catch (const std::exception& e) {
      std::cerr << "ostd calibrate spaam: " << e.what() << std::endl;
    }
    status = 1;
  });
}

}  // namespace ostd::commands
