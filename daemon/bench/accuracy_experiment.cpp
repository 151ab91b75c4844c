#include "daemon/bench/accuracy_experiment.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <numbers>
#include <ostream>
#include <set>

#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/capture/sim_source.hpp"
#include "daemon/common/error.hpp"
#include "daemon/model/transform.hpp"

namespace ostd::bench {
namespace {

Eigen::Vector3d apply(const Eigen::Matrix4d& T, const Eigen::Vector3d& p) {
  return T.topLeftCorner<3, 3>() * p + T.topRightCorner<3, 1>();
}

// The marker's corners A–D in marker coordinates, ArUco's order.
std::array<Eigen::Vector3d, 4> marker_corners(double side) {
  const double h = 0.5 * side;
  return {Eigen::Vector3d(-h, h, 0), Eigen::Vector3d(h, h, 0), Eigen::Vector3d(h, -h, 0),
          Eigen::Vector3d(-h, -h, 0)};
}

// Corners A–D of the experiment's marker in the case frame: the one marker, or the layout
// marker at the origin (else the first), placed by its T_case_marker.
std::array<Eigen::Vector3d, 4> experiment_corners(const ExperimentOptions& o) {
  if (o.layout.empty()) return marker_corners(o.tracking.marker_size_mm);
  const config::LayoutMarker* m = &o.layout.front();
  for (const config::LayoutMarker& candidate : o.layout) {
    if (candidate.T_case_marker[3] == 0 && candidate.T_case_marker[7] == 0 &&
        candidate.T_case_marker[11] == 0) {
      m = &candidate;
      break;
    }
  }
  Eigen::Matrix4d T;
  for (int i = 0; i < 16; ++i) T(i / 4, i % 4) = m->T_case_marker[static_cast<std::size_t>(i)];
  std::array<Eigen::Vector3d, 4> corners = marker_corners(m->size_mm);
  for (Eigen::Vector3d& c : corners) c = T.topLeftCorner<3, 3>() * c + T.topRightCorner<3, 1>();
  return corners;
}

// The spread of 3-D positions: the RMS over x, y, z of their standard deviations.
struct Spread {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Vector3d sum_sq = Eigen::Vector3d::Zero();
  int n = 0;
  void add(const Eigen::Vector3d& p) {
    sum += p;
    sum_sq += p.cwiseProduct(p);
    ++n;
  }
  double deviation() const {
    if (n < 2) return 0;
    const Eigen::Vector3d var = (sum_sq - sum.cwiseProduct(sum) / n) / (n - 1);
    return std::sqrt(std::max(0.0, var.sum()));
  }
};

// Runs one camera × condition. The sweep's positions are visited in the paper's order
// (zero, left, back, right, back); each frame has its own noise draw.
ConditionResult run_condition(const ExperimentOptions& o, const CameraSetup& camera,
                              ConditionedSim& sim, const ImageCondition& condition,
                              uint64_t seed_base) {
  ConditionResult r;
  r.camera = camera.name;
  r.condition = condition.name;
  // The tracker gets the camera the frames were rendered with: this experiment measures
  // tracking, not calibration.
  tracking::MarkerTracker tracker(o.tracking, intrinsics_of(camera.sim), distortion_of(camera.sim),
                                  o.tracker, o.layout);
  const std::array<Eigen::Vector3d, 4> corners = experiment_corners(o);
  const std::vector<int> sweep = capture::xy_table_sweep(o.sim.steps);
  const std::set<int> positions(sweep.begin(), sweep.end());
  std::map<int, std::array<double, 8>> corner_sum;  // per step: x A–D, y A–D
  std::map<int, int> corner_n;

  std::vector<double> lateral, depth, rotation, corner_px, reg_px, reg_mm;
  double bias_sum = 0;
  cv::Mat gray;
  uint64_t seed = seed_base;
  // The frames' capture times at the camera's rate, for the tracker's motion model.
  const auto frame_us = static_cast<int64_t>(1e6 / o.fps);
  int64_t t_us = 0;
  for (int step : sweep) {
    const Eigen::Matrix4d truth = sim.pose(step);
    for (int f = 0; f < o.frames_per_step; ++f) {
      sim.frame(step, condition, seed++, gray);
      ++r.frames;
      const tracking::TrackResult t = tracker.track(gray, t_us += frame_us);
      if (!t.detected) continue;
      ++r.detected;
      const Eigen::Vector3d dt =
          t.T_cam_marker.topRightCorner<3, 1>() - truth.topRightCorner<3, 1>();
      lateral.push_back(std::hypot(dt.x(), dt.y()));
      depth.push_back(std::abs(dt.z()));
      rotation.push_back(model::rotation_angle_deg(t.T_cam_marker, truth));

      const Eigen::Vector2d centre = sim.camera().project(truth.topRightCorner<3, 1>());
      std::array<double, 8>& sum = corner_sum[step];
      for (std::size_t i = 0; i < 4; ++i) {
        const Eigen::Vector2d want = sim.camera().project(apply(truth, corners[i]));
        const Eigen::Vector2d got(t.corners[i].x, t.corners[i].y);
        corner_px.push_back((got - want).norm());
        bias_sum += (got - want).dot((want - centre).normalized());
        const Eigen::Vector3d e = apply(t.T_cam_marker, corners[i]) - apply(truth, corners[i]);
        sum[i] += e.x();
        sum[4 + i] += e.y();
      }
      ++corner_n[step];

      const Eigen::Vector2d shown =
          model::project_to_display(o.calibration, t.T_cam_marker, o.implant_site_mm);
      const Eigen::Vector2d wanted =
          model::project_to_display(o.calibration, truth, o.implant_site_mm);
      // Display pixels per millimetre at the jaw: the implant site moved 1 mm along the
      // camera's x, through the same projection.
      const Eigen::Vector3d moved =
          o.implant_site_mm + truth.topLeftCorner<3, 3>().transpose() * Eigen::Vector3d::UnitX();
      const double px_per_mm =
          (model::project_to_display(o.calibration, truth, moved) - wanted).norm();
      reg_px.push_back((shown - wanted).norm());
      reg_mm.push_back((shown - wanted).norm() / px_per_mm);
    }
  }
  r.lateral_mm = stats_of(lateral);
  r.depth_mm = stats_of(depth);
  r.rotation_deg = stats_of(rotation);
  r.corner_px = stats_of(corner_px);
  r.corner_bias_px = corner_px.empty() ? 0 : bias_sum / static_cast<double>(corner_px.size());
  r.registration_px = stats_of(reg_px);
  r.registration_mm = stats_of(reg_mm);
  for (int step : positions) {
    const auto n = corner_n.find(step);
    if (n == corner_n.end()) continue;
    const std::array<double, 8>& sum = corner_sum[step];
    r.table_mm.push_back(step * o.sim.step_mm);
    std::array<double, 4> x{}, y{};
    for (std::size_t i = 0; i < 4; ++i) {
      x[i] = sum[i] / n->second;
      y[i] = sum[4 + i] / n->second;
    }
    r.corner_x_mm.push_back(x);
    r.corner_y_mm.push_back(y);
  }

  // Jitter: the marker still at the table's zero, a fresh noise draw per frame; raw, and
  // through the pose filter at the camera's frame rate once it has settled (a third of
  // the frames, at most one second).
  tracking::PoseFilter filter(o.filter);
  const int settle = std::min(o.jitter_frames / 3, static_cast<int>(o.fps));
  Spread raw, filtered;
  for (int f = 0; f < o.jitter_frames; ++f) {
    sim.frame(0, condition, seed++, gray);
    const tracking::TrackResult t = tracker.track(gray, t_us += frame_us);
    if (!t.detected) continue;
    raw.add(t.T_cam_marker.topRightCorner<3, 1>());
    const Eigen::Matrix4d smooth = filter.update(t.T_cam_marker, f * frame_us);
    if (f >= settle) filtered.add(smooth.topRightCorner<3, 1>());
  }
  r.jitter_detected = raw.n;
  r.jitter_mm = raw.deviation();
  r.jitter_filtered_mm = filtered.deviation();
  return r;
}

std::string fixed(double v, int decimals) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

std::string triple(const Stats& s, int decimals) {
  return fixed(s.mean, decimals) + " " + fixed(s.p95, decimals) + " " + fixed(s.max, decimals);
}

}  // namespace

std::vector<ImageCondition> standard_conditions() {
  // The sim's default webcam (σ 2 grey levels, 0.6 px optics blur) is the base of every
  // condition but "clean"; each then adds the one thing it is named after.
  std::vector<ImageCondition> c;
  c.push_back({"clean", 0.0, 0.0, 0.0, 1.0, 0.0});
  c.push_back({"noise", 2.0, 0.6, 0.0, 1.0, 0.0});
  c.push_back({"noise-x3", 6.0, 0.6, 0.0, 1.0, 0.0});
  // 4 px at 640×480 is 3 mm of travel at 400 mm in one exposure: a head turning at
  // ~90 mm/s with a 1/30 s shutter.
  c.push_back({"motion-blur", 2.0, 0.6, 4.0, 1.0, 0.0});
  c.push_back({"defocus", 2.0, 1.5, 0.0, 1.0, 0.0});
  c.push_back({"dim", 2.0, 0.6, 0.0, 0.3, 0.0});
  // Bright light: the marker's white and the quiet zone clip at 255 (by 20 %).
  c.push_back({"bright", 2.0, 0.6, 0.0, 1.3, 0.0});
  c.push_back({"uneven-light", 2.0, 0.6, 0.0, 1.0, 0.4});
  return c;
}

ExperimentOptions default_experiment(const config::Config& config,
                                     const model::Calibration& calibration, bool quick,
                                     const std::vector<config::LayoutMarker>& layout) {
  ExperimentOptions o;
  o.sim = config.sim;
  o.tracking = config.tracking;
  o.layout = layout;
  o.calibration = calibration;
  o.conditions = standard_conditions();
  o.cameras = {scaled_camera(config.sim, 640, 480), scaled_camera(config.sim, 1280, 720)};
  o.frames_per_step = quick ? 2 : config.sim.frames_per_step;
  o.jitter_frames = quick ? 12 : 100;
  o.fps = config.camera.fps;
  o.filter = tracking::filter_options(config.filter);
  return o;
}

Stats stats_of(std::vector<double> v) {
  Stats s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  double sum = 0;
  for (double x : v) sum += x;
  s.mean = sum / static_cast<double>(v.size());
  const std::size_t k = static_cast<std::size_t>(std::ceil(0.95 * static_cast<double>(v.size())));
  s.p95 = v[std::min(v.size() - 1, k == 0 ? 0 : k - 1)];
  s.max = v.back();
  return s;
}

std::vector<ConditionResult> run_accuracy_experiment(const ExperimentOptions& o) {
  std::vector<ConditionResult> rows;
  for (const CameraSetup& camera : o.cameras) {
    ConditionedSim sim(camera, o.tracking, o.layout);
    uint64_t seed = static_cast<uint64_t>(o.sim.seed) << 32;
    for (const ImageCondition& condition : o.conditions) {
      rows.push_back(run_condition(o, camera, sim, condition, seed));
      seed += 1u << 20;
    }
  }
  return rows;
}

void print_accuracy_table(std::ostream& out, const ExperimentOptions& o,
                          const std::vector<ConditionResult>& rows) {
  char line[400];
  const std::string target = o.layout.empty()
                                 ? fixed(o.tracking.marker_size_mm, 0) + " mm marker"
                                 : "layout of " + std::to_string(o.layout.size()) + " markers";
  out << "ostd bench accuracy: " << target << " at " << o.sim.distance_mm << " mm, XY table +-"
      << o.sim.steps * o.sim.step_mm << " mm in " << o.sim.step_mm << " mm steps, "
      << o.frames_per_step << " frames per position, " << o.jitter_frames
      << " still frames; corner refinement " << tracking::to_string(o.tracker.refinement)
      << "; implant site (" << o.implant_site_mm.x() << ", " << o.implant_site_mm.y() << ", "
      << o.implant_site_mm.z() << ") mm\n";
  out << "errors against the rendered truth: mean p95 max; jitter = std-dev of the position "
         "with the marker still (3-D), raw and after the pose filter; registration = implant "
         "site on the microdisplay\n";
  std::snprintf(line, sizeof line, "%-9s %-13s %-9s %-17s %-17s %-17s %-9s %-9s %-8s %-9s %-8s\n",
                "camera", "condition", "detected", "lateral mm", "depth mm", "rotation deg",
                "jitter mm", "jitter mm", "reg p95", "reg p95", "corner");
  out << line;
  std::snprintf(line, sizeof line, "%-9s %-13s %-9s %-17s %-17s %-17s %-9s %-9s %-8s %-9s %-8s\n",
                "", "", "", "mean p95 max", "mean p95 max", "mean p95 max", "raw", "filtered",
                "disp px", "mm jaw", "bias px");
  out << line;
  for (const ConditionResult& r : rows) {
    const std::string det = std::to_string(r.detected) + "/" + std::to_string(r.frames);
    std::snprintf(line, sizeof line, "%-9s %-13s %-9s %-17s %-17s %-17s %-9s %-9s %-8s %-9s %-8s\n",
                  r.camera.c_str(), r.condition.c_str(), det.c_str(),
                  triple(r.lateral_mm, 3).c_str(), triple(r.depth_mm, 3).c_str(),
                  triple(r.rotation_deg, 3).c_str(), fixed(r.jitter_mm, 4).c_str(),
                  fixed(r.jitter_filtered_mm, 4).c_str(), fixed(r.registration_px.p95, 3).c_str(),
                  fixed(r.registration_mm.p95, 3).c_str(), fixed(r.corner_bias_px, 3).c_str());
    out << line;
  }
  out << "goals at 640x480 (issue 4): lateral < 0.2 mm, depth < 1 mm, rotation < 0.3 deg, "
         "jitter < 0.05 mm, registration p95 < 0.5 mm\n";
}

void write_fig8_plot(const std::filesystem::path& png, const std::vector<ConditionResult>& rows,
                     const std::string& condition) {
  std::vector<const ConditionResult*> shown;
  for (const ConditionResult& r : rows) {
    if (r.condition == condition && !r.table_mm.empty()) shown.push_back(&r);
  }
  if (shown.empty()) throw Error("bench accuracy: no results for condition \"" + condition + "\"");
  const int panel_w = 620, panel_h = 380;
  cv::Mat canvas(panel_h * static_cast<int>(shown.size()) + 40, 2 * panel_w, CV_8UC3,
                 cv::Scalar(255, 255, 255));
  const cv::Scalar colours[4] = {cv::Scalar(40, 40, 220), cv::Scalar(40, 160, 40),
                                 cv::Scalar(200, 90, 30), cv::Scalar(0, 150, 230)};
  const char* names[4] = {"A", "B", "C", "D"};
  const auto text = [&](const std::string& s, cv::Point at, double scale = 0.45) {
    cv::putText(canvas, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
  };
  text("Error of the marker's corners A-D against the XY table position (" + condition +
           "; A top-left, B top-right, C bottom-right, D bottom-left)",
       cv::Point(20, 26), 0.5);
  for (std::size_t row = 0; row < shown.size(); ++row) {
    const ConditionResult& r = *shown[row];
    for (int axis = 0; axis < 2; ++axis) {
      const std::vector<std::array<double, 4>>& e = axis == 0 ? r.corner_x_mm : r.corner_y_mm;
      const cv::Point origin(axis * panel_w, 40 + static_cast<int>(row) * panel_h);
      const cv::Rect plot(origin.x + 80, origin.y + 40, panel_w - 120, panel_h - 110);
      // A symmetric range rounded up to a tick step of 1, 2 or 5 × 10^k.
      double extent = 1e-3;
      for (const auto& a : e) {
        for (double v : a) extent = std::max(extent, std::abs(v));
      }
      const double raw = extent / 2.0;
      const double mag = std::pow(10.0, std::floor(std::log10(raw)));
      const double tick = raw / mag <= 1   ? mag
                          : raw / mag <= 2 ? 2 * mag
                          : raw / mag <= 5 ? 5 * mag
                                           : 10 * mag;
      const double ymax = tick * std::ceil(extent / tick);
      const double xmin = r.table_mm.front(), xmax = r.table_mm.back();
      const auto to_px = [&](double x, double y) {
        const double fx = xmax > xmin ? (x - xmin) / (xmax - xmin) : 0.5;
        return cv::Point(
            plot.x + static_cast<int>(std::lround(fx * plot.width)),
            plot.y + static_cast<int>(std::lround((ymax - y) / (2 * ymax) * plot.height)));
      };
      cv::rectangle(canvas, plot, cv::Scalar(0, 0, 0), 1);
      cv::line(canvas, to_px(xmin, 0), to_px(xmax, 0), cv::Scalar(180, 180, 180), 1);
      for (double y = -ymax; y <= ymax + 1e-9 * ymax; y += tick) {
        const cv::Point p = to_px(xmin, y);
        cv::line(canvas, p, p + cv::Point(-5, 0), cv::Scalar(0, 0, 0), 1);
        text(fixed(y, tick < 0.01 ? 3 : tick < 0.1 ? 2 : 1), p + cv::Point(-62, 5), 0.4);
      }
      for (double x : r.table_mm) {
        const cv::Point p = to_px(x, -ymax);
        cv::line(canvas, p, p + cv::Point(0, 5), cv::Scalar(0, 0, 0), 1);
        text(fixed(x, 0), p + cv::Point(-10, 20), 0.4);
      }
      for (std::size_t c = 0; c < 4; ++c) {
        for (std::size_t i = 0; i < e.size(); ++i) {
          const cv::Point p = to_px(r.table_mm[i], e[i][c]);
          if (i > 0) {
            cv::line(canvas, to_px(r.table_mm[i - 1], e[i - 1][c]), p, colours[c], 2, cv::LINE_AA);
          }
          cv::circle(canvas, p, 3, colours[c], cv::FILLED, cv::LINE_AA);
        }
        // Legend, top right inside the plot.
        const cv::Point l(plot.br().x - 60, plot.y + 16 + 18 * static_cast<int>(c));
        cv::line(canvas, l, l + cv::Point(22, 0), colours[c], 2, cv::LINE_AA);
        text(names[c], l + cv::Point(28, 5), 0.45);
      }
      text(std::string(axis == 0 ? "(a) error in x, " : "(b) error in y, ") + r.camera,
           cv::Point(plot.x, plot.y - 12), 0.5);
      text("XY table position (mm)", cv::Point(plot.x + plot.width / 2 - 80, plot.br().y + 40));
      text("error (mm)", cv::Point(origin.x + 8, plot.y - 28), 0.45);
    }
  }
  if (!cv::imwrite(png.string(), canvas)) {
    throw Error("bench accuracy: cannot write the plot " + png.string());
  }
}

std::vector<RefinementResult> compare_refinements(const ExperimentOptions& base,
                                                  const std::vector<std::string>& conditions) {
  using tracking::CornerRefinement;
  std::vector<RefinementResult> methods;
  const auto add = [&](std::string name, CornerRefinement m, int window, int iterations,
                       double accuracy) {
    RefinementResult r;
    r.method = std::move(name);
    r.tracker = base.tracker;
    r.tracker.refinement = m;
    r.tracker.subpix_window_px = window;
    r.tracker.subpix_max_iterations = iterations;
    r.tracker.subpix_min_accuracy_px = accuracy;
    methods.push_back(r);
  };
  add("none", CornerRefinement::kNone, 5, 30, 0.1);
  add("subpix w5 acc0.1 (OpenCV)", CornerRefinement::kSubpix, 5, 30, 0.1);
  add("subpix w5 acc0.01", CornerRefinement::kSubpix, 5, 100, 0.01);
  add("subpix w3 acc0.01", CornerRefinement::kSubpix, 3, 100, 0.01);
  add("subpix cell acc0.01", CornerRefinement::kSubpix, 0, 100, 0.01);
  add("contour", CornerRefinement::kContour, 5, 30, 0.1);
  add("apriltag", CornerRefinement::kAprilTag, 5, 30, 0.1);
  add("edge-lines", CornerRefinement::kEdgeLines, 5, 30, 0.1);

  ExperimentOptions o = base;
  o.cameras.resize(1);
  o.conditions.clear();
  for (const ImageCondition& c : base.conditions) {
    if (std::find(conditions.begin(), conditions.end(), c.name) != conditions.end()) {
      o.conditions.push_back(c);
    }
  }
  for (RefinementResult& m : methods) {
    o.tracker = m.tracker;
    m.rows = run_accuracy_experiment(o);
  }
  return methods;
}

void print_refinement_table(std::ostream& out, const std::vector<RefinementResult>& results) {
  if (results.empty() || results.front().rows.empty()) return;
  out << "corner refinement on " << results.front().rows.front().camera
      << " (corner = refined corner to its true image; bias > 0 outwards)\n";
  char line[300];
  std::snprintf(line, sizeof line, "%-26s %-13s %-9s %-8s %-8s %-8s %-9s %-9s %-9s\n", "method",
                "condition", "detected", "corner", "corner", "bias", "lateral", "depth",
                "rotation");
  out << line;
  std::snprintf(line, sizeof line, "%-26s %-13s %-9s %-8s %-8s %-8s %-9s %-9s %-9s\n", "", "", "",
                "mean px", "p95 px", "px", "mean mm", "mean mm", "mean deg");
  out << line;
  for (const RefinementResult& m : results) {
    for (const ConditionResult& r : m.rows) {
      const std::string det = std::to_string(r.detected) + "/" + std::to_string(r.frames);
      std::snprintf(line, sizeof line, "%-26s %-13s %-9s %-8s %-8s %-8s %-9s %-9s %-9s\n",
                    m.method.c_str(), r.condition.c_str(), det.c_str(),
                    fixed(r.corner_px.mean, 3).c_str(), fixed(r.corner_px.p95, 3).c_str(),
                    fixed(r.corner_bias_px, 3).c_str(), fixed(r.lateral_mm.mean, 3).c_str(),
                    fixed(r.depth_mm.mean, 3).c_str(), fixed(r.rotation_deg.mean, 3).c_str());
      out << line;
    }
  }
}

}  // namespace ostd::bench
