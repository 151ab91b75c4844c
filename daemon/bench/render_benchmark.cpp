#include "daemon/bench/render_benchmark.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <ostream>

#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/common/error.hpp"
#include "overlay/display.hpp"

namespace ostd::bench {
namespace {

using Clock = std::chrono::steady_clock;

// A view that fills the display with the jaw, as a calibrated box with a magnifying eyepiece
// does: the eye 180 mm above and in front of the jaw, a focal length of 0.9 display widths.
Eigen::Matrix<double, 3, 4> view(int width, int height) {
  const Eigen::Vector3d eye(0, -130, 180), target(0, -50, 10), up(0, 1, 0);
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = z.cross(-up).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R;
  R.row(0) = x.transpose();
  R.row(1) = y.transpose();
  R.row(2) = z.transpose();
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = K(1, 1) = 0.9 * width;
  K(0, 2) = 0.5 * (width - 1);
  K(1, 2) = 0.5 * (height - 1);
  Eigen::Matrix<double, 3, 4> Rt;
  Rt.leftCols<3>() = R;
  Rt.col(3) = -R * eye;
  return K * Rt;
}

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
}

}  // namespace

overlay::VolumeImage jaw_phantom(int side) {
  overlay::VolumeImage v;
  v.nx = v.ny = v.nz = side;
  const double h = 60.0 / side;
  v.T_marker_voxel.setIdentity();
  v.T_marker_voxel.diagonal().head<3>().setConstant(h);
  // The cube's centre at the example jaw's: (0, −50, 12) in the case frame.
  v.T_marker_voxel.topRightCorner<3, 1>() =
      Eigen::Vector3d(0, -50, 12) - Eigen::Vector3d::Constant(0.5 * h * (side - 1));
  v.values.resize(static_cast<std::size_t>(side) * side * side);
  for (int k = 0; k < side; ++k) {
    for (int j = 0; j < side; ++j) {
      for (int i = 0; i < side; ++i) {
        const Eigen::Vector3d p = (v.T_marker_voxel * Eigen::Vector4d(i, j, k, 1)).head<3>() -
                                  Eigen::Vector3d(0, -50, 12);
        // The arch: a horseshoe of radius 20 mm in the xy plane, open towards +y, its bone a
        // tube of radius 7 mm with a 1.5 mm cortical shell and a 1.25 mm canal inside.
        const double angle = std::atan2(p.x(), -p.y());
        const double along = std::clamp(angle, -2.2, 2.2);
        const Eigen::Vector3d centre(20 * std::sin(along), -20 * std::cos(along), 0);
        const double r = (p - centre).norm();
        const Eigen::Vector3d canal_centre = centre + Eigen::Vector3d(0, 0, -2);
        double hu = -1000;
        if (r < 7) hu = r > 5.5 ? 1700 : 450;
        if ((p - canal_centre).norm() < 1.25) hu = 30;
        v.values[(static_cast<std::size_t>(k) * side + j) * side + i] = static_cast<float>(hu);
      }
    }
  }
  return v;
}

std::vector<RenderRow> run_render_benchmark(const RenderBenchmarkOptions& o) {
  if (o.frames < 1) throw Error("bench render: --frames must be at least 1");
  std::vector<RenderRow> rows;
  std::map<int, overlay::VolumeImage> phantoms;
  for (int side : o.volume_sides) phantoms[side] = jaw_phantom(side);
  for (const auto& [width, height] : o.displays) {
    std::unique_ptr<overlay::Display> display = overlay::open_offscreen_display(width, height);
    overlay::DrawParams params;
    params.P_display_marker = view(width, height);
    params.state = overlay::TrackingState::kTracking;
    const auto time = [&](overlay::Renderer& renderer, RenderRow row) {
      std::vector<double> ms;
      for (int f = -2; f < o.frames; ++f) {
        const auto t0 = Clock::now();
        renderer.draw(params);
        display->present();
        if (f >= 0)
          ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
      }
      row.width = display->width();
      row.height = display->height();
      row.ms_p50 = percentile(ms, 0.5);
      row.ms_p90 = percentile(ms, 0.9);
      rows.push_back(row);
    };
    if (!o.surfaces.empty()) {
      overlay::Renderer surfaces(*display, o.surfaces);
      time(surfaces, RenderRow{0, 0, 0, "surfaces"});
    }
    if (o.case_scan) {
      overlay::Renderer own(*display, o.surfaces, o.case_scan);
      time(own, RenderRow{0, 0, 0, "case scan"});
      overlay::SceneVolume half = *o.case_scan;
      half.options.resolution_scale = 0.5f * o.case_scan->options.resolution_scale;
      overlay::Renderer halved(*display, o.surfaces, half);
      time(halved, RenderRow{0, 0, 0, "case scan@1/2"});
    }
    for (int side : o.volume_sides) {
      for (const std::string mode : {"volume", "volume+shading", "volume+shading@1/2"}) {
        overlay::VolumeRenderOptions options;
        options.transfer = overlay::transfer_preset("bone");
        options.shading = mode != "volume";
        options.resolution_scale = mode.find("1/2") != std::string::npos ? 0.5f : 1.0f;
        overlay::Renderer renderer(*display, o.surfaces,
                                   overlay::SceneVolume{phantoms[side], options});
        time(renderer, RenderRow{0, 0, side, mode});
      }
    }
  }
  return rows;
}

void print_render_table(std::ostream& out, const std::vector<RenderRow>& rows) {
  out << "ostd bench render: the paper's Fig. 6, frames per second against the volume's size "
         "and the display's resolution (a jaw phantom over 60 mm, the bone preset, ray step "
         "0.5 voxel, drawn with the case's surfaces; surfaces = the surfaces alone; @1/2 = the "
         "rays cast at half the display's resolution and scaled up); ms p50/p90 per frame "
         "including glFinish\n";
  char line[200];
  std::snprintf(line, sizeof line, "%-10s %-8s %-20s %-16s %-8s\n", "display", "voxels", "mode",
                "ms p50/p90", "fps");
  out << line;
  for (const RenderRow& r : rows) {
    const std::string display = std::to_string(r.width) + "x" + std::to_string(r.height);
    const std::string voxels = r.side ? std::to_string(r.side) + "^3" : "-";
    char ms[40];
    std::snprintf(ms, sizeof ms, "%.2f/%.2f", r.ms_p50, r.ms_p90);
    std::snprintf(line, sizeof line, "%-10s %-8s %-20s %-16s %-8.1f\n", display.c_str(),
                  voxels.c_str(), r.mode.c_str(), ms, r.fps());
    out << line;
  }
}

void write_fig6_plot(const std::filesystem::path& png, const std::vector<RenderRow>& rows) {
  std::vector<std::pair<int, int>> displays;
  for (const RenderRow& r : rows) {
    if (std::find(displays.begin(), displays.end(), std::pair{r.width, r.height}) ==
        displays.end()) {
      displays.emplace_back(r.width, r.height);
    }
  }
  if (displays.empty()) throw Error("bench render: nothing to plot");
  const int panel_w = 420, panel_h = 300;
  cv::Mat canvas(panel_h + 60, panel_w * static_cast<int>(displays.size()), CV_8UC3,
                 cv::Scalar(255, 255, 255));
  double fps_max = 1;
  int side_max = 1;
  for (const RenderRow& r : rows) {
    fps_max = std::max(fps_max, r.fps());
    side_max = std::max(side_max, r.side);
  }
  fps_max = 10 * std::ceil(fps_max / 10);
  const auto text = [&](const std::string& s, cv::Point at, double scale = 0.42) {
    cv::putText(canvas, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
  };
  text("Frames per second against the volume's voxels a side (the paper's Fig. 6)",
       cv::Point(12, 22), 0.5);
  const std::map<std::string, cv::Scalar> colours = {
      {"volume", cv::Scalar(200, 90, 30)},
      {"volume+shading", cv::Scalar(40, 40, 220)},
      {"volume+shading@1/2", cv::Scalar(0, 150, 230)},
      {"surfaces", cv::Scalar(40, 160, 40)}};
  for (std::size_t d = 0; d < displays.size(); ++d) {
    const cv::Rect plot(static_cast<int>(d) * panel_w + 55, 50, panel_w - 80, panel_h - 60);
    cv::rectangle(canvas, plot, cv::Scalar(0, 0, 0), 1);
    const auto at = [&](double side, double fps) {
      return cv::Point(plot.x + static_cast<int>(std::lround(side / side_max * plot.width)),
                       plot.br().y - static_cast<int>(std::lround(fps / fps_max * plot.height)));
    };
    for (double f = 0; f <= fps_max + 1e-9; f += fps_max / 5) {
      text(std::to_string(static_cast<int>(f)), at(0, f) + cv::Point(-32, 4), 0.38);
    }
    for (const RenderRow& r : rows) {
      if (r.side && r.width == displays[d].first && r.height == displays[d].second) {
        text(std::to_string(r.side), at(r.side, 0) + cv::Point(-10, 16), 0.38);
      }
    }
    for (const auto& [mode, colour] : colours) {
      cv::Point previous(-1, -1);
      for (const RenderRow& r : rows) {
        if (r.mode != mode || r.width != displays[d].first || r.height != displays[d].second)
          continue;
        if (mode == "surfaces") {
          cv::line(canvas, at(0, r.fps()), at(side_max, r.fps()), colour, 1, cv::LINE_AA);
          continue;
        }
        const cv::Point p = at(r.side, r.fps());
        if (previous.x >= 0) cv::line(canvas, previous, p, colour, 2, cv::LINE_AA);
        cv::circle(canvas, p, 3, colour, cv::FILLED, cv::LINE_AA);
        previous = p;
      }
    }
    text(std::to_string(displays[d].first) + "x" + std::to_string(displays[d].second),
         cv::Point(plot.x, plot.y - 8), 0.45);
  }
  int x = 20;
  for (const auto& [mode, colour] : colours) {
    cv::line(canvas, cv::Point(x, panel_h + 40), cv::Point(x + 25, panel_h + 40), colour, 2);
    text(mode, cv::Point(x + 30, panel_h + 44));
    x += 200;
  }
  if (!cv::imwrite(png.string(), canvas)) throw Error("bench render: cannot write " + png.string());
}

}  // namespace ostd::bench
