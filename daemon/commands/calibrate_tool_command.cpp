#include "daemon/commands/calibrate_tool_command.hpp"

#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>
#include <vector>

#include <CLI/CLI.hpp>
#include <opencv2/core.hpp>

#include "daemon/calibration/calibration_file.hpp"
#include "daemon/calibration/calibration_store.hpp"
#include "daemon/common/error.hpp"
#include "daemon/config/tool_parser.hpp"
#include "daemon/model/pivot_solver.hpp"
#include "daemon/model/transform.hpp"
#include "daemon/runtime/frame_loop.hpp"
#include "daemon/runtime/output_devices.hpp"
#include "daemon/runtime/session.hpp"
#include "daemon/tracking/marker_tracker.hpp"

namespace ostd::commands {
namespace {

std::string fixed(double v, int decimals) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(decimals) << v;
  return s.str();
}

std::string triple(const Eigen::Vector3d& v, int decimals) {
  return "(" + fixed(v.x(), decimals) + ", " + fixed(v.y(), decimals) + ", " +
         fixed(v.z(), decimals) + ")";
}

int run(const CalibrateToolArgs& a, std::ostream& out, std::ostream& err) {
  const runtime::Session session = runtime::load_session(
      a.config.empty() ? runtime::default_config_path() : a.config, runtime::Overrides{a.input});
  const config::Config& cfg = session.config;
  if (!session.tool) {
    err << "ostd calibrate tool: " << cfg.file.string()
        << ": no tool: name the handpiece's tool file in [tool] file" << std::endl;
    return 1;
  }
  const config::Tool& tool = *session.tool;
  const std::filesystem::path target = a.out.empty() ? cfg.tool.calibration : a.out;
  const std::optional<capture::SimTool> sim_tool = session.simulated_tool();
  std::unique_ptr<capture::FrameSource> source = runtime::open_camera(
      cfg, session.calibration, session.case_description.markers, sim_tool ? &*sim_tool : nullptr);
  tracking::MarkerTracker tracker(
      cfg.tracking, session.calibration.camera, session.calibration.distortion,
      tracking::tracker_options(cfg.tracking), session.case_description.markers, tool.markers);

  // Poses of the tool in the case frame (the jaw in view too) and in the camera frame.
  std::vector<Eigen::Matrix4d> in_case, in_camera;
  std::vector<tracking::TrackResult> results;
  int frames = 0;
  const std::string source_name = source->describe();
  for (; a.frames == 0 || frames < a.frames; ++frames) {
    std::optional<capture::Frame> frame = source->next();
    if (!frame) break;
    if (frame->down ||
        !runtime::frame_size_problem(frame->gray, session.calibration, source_name).empty()) {
      continue;
    }
    tracker.track_all(frame->gray, frame->t_capture_us, results);
    const tracking::TrackResult& jaw = results[0];
    const tracking::TrackResult& hp = results[1];
    // An unsettled planar ambiguity may put the tool a few degrees off: not a pose to fit.
    if (!hp.detected || !hp.verified || hp.ambiguous) continue;
    in_camera.push_back(hp.T_cam_marker);
    if (jaw.detected && jaw.verified && !jaw.ambiguous) {
      in_case.push_back(model::invert_rigid(jaw.T_cam_marker) * hp.T_cam_marker);
    }
  }

  model::PivotOptions options;
  options.max_rms_mm = cfg.tool.max_rms_mm;
  options.min_rotation_deg = cfg.tool.min_rotation_deg;
  // The case frame when the jaw was in view in most of the tool's frames.
  const bool case_frame = in_case.size() * 5 >= in_camera.size() * 4 && !in_case.empty();
  const std::vector<Eigen::Matrix4d>& poses = case_frame ? in_case : in_camera;
  out << "ostd calibrate tool: \"" << tool.name << "\" from " << source_name << "\n"
      << "  frames " << frames << ", tool tracked in " << in_camera.size() << ", with the jaw in "
      << in_case.size() << "; fitted in the " << (case_frame ? "case" : "camera") << " frame"
      << (case_frame ? "" : " (the jaw mostly out of view: keep the head still)") << "\n";
  const model::PivotResult r = model::solve_pivot(poses, options);
  if (r.frames >= options.min_frames) {
    out << "  tip in the tool frame " << triple(r.tip_tool, 3) << " mm";
    if (tool.tip_mm) {
      const Eigen::Vector3d nominal((*tool.tip_mm)[0], (*tool.tip_mm)[1], (*tool.tip_mm)[2]);
      out << ", " << fixed((r.tip_tool - nominal).norm(), 3) << " mm from the drawing's";
    }
    out << "\n  divot " << triple(r.pivot_ref, 2) << " mm (" << (case_frame ? "case" : "camera")
        << " frame)\n"
        << "  residual RMS " << fixed(r.rms_mm, 3) << " mm, max " << fixed(r.max_residual_mm, 3)
        << " mm (limit " << fixed(options.max_rms_mm, 2) << ")\n"
        << "  swing " << fixed(r.widest_span_deg, 1) << " deg and " << fixed(r.rotation_span_deg, 1)
        << " deg about two axes (at least " << fixed(options.min_rotation_deg, 1) << ")\n";
  }
  out << std::flush;
  if (!r.ok()) {
    err << "ostd calibrate tool: refused, nothing written: " << r.problem << std::endl;
    return 1;
  }

  config::ToolCalibration cal;
  cal.tool = tool.name;
  cal.method = "pivot";
  cal.date = calibration::utc_now_iso();
  cal.tip_mm = {r.tip_tool.x(), r.tip_tool.y(), r.tip_tool.z()};
  cal.axis = tool.axis;
  cal.pivot_mm = {r.pivot_ref.x(), r.pivot_ref.y(), r.pivot_ref.z()};
  cal.rms_mm = r.rms_mm;
  cal.rotation_span_deg = r.rotation_span_deg;
  cal.frames = r.frames;
  const std::string text = config::format_tool_calibration(cal);
  // Read back before it is stored: what is written is what the daemon will read.
  const config::Parsed<config::ToolCalibration> check =
      config::parse_tool_calibration_text(text, target);
  if (!check.value) throw Error(check.problems.front().to_string());
  const std::filesystem::path entry =
      calibration::CalibrationStore(target, calibration::CalibrationStore::kDefaultKeep, ".toml")
          .commit_text(text, cal.method, [&target](const std::string& current) {
            const config::Parsed<config::ToolCalibration> p =
                config::parse_tool_calibration_text(current, target);
            if (!p.value) throw Error(target.string() + ": not a tool calibration");
            return p.value->method;
          });
  out << "wrote " << target.string() << " (history: " << entry.string() << ")" << std::endl;
  return 0;
}

}  // namespace

int calibrate_tool(const CalibrateToolArgs& args, std::ostream& out, std::ostream& err) {
  try {
    return run(args, out, err);
  } catch (const cv::Exception& e) {
    err << "ostd calibrate tool: OpenCV: " << e.what() << std::endl;
  } catch (const std::exception& e) {
    err << "ostd calibrate tool: " << e.what() << std::endl;
  }
  return 1;
}

void add_calibrate_tool_command(CLI::App& calibrate, int& status) {
  auto args = std::make_shared<CalibrateToolArgs>();
  args->config = runtime::default_config_path();
  CLI::App* sub = calibrate.add_subcommand(
      "tool",
      "Pivot-calibrate the handpiece: its tip held in a divot while it is swung; the tip "
      "in the tool frame goes to [tool] calibration");
  sub->add_option("--config", args->config, "Configuration file")->capture_default_str();
  sub->add_option("--input", args->input,
                  "Frame source URI, over camera.source (v4l2:, libcamera:, images:, video:, sim:)")
      ->required();
  sub->add_option("--frames", args->frames, "Stop after N frames (0: until the source ends)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--out", args->out,
                  "Tool calibration file to write (default: the config's tool.calibration)");
  sub->callback([args, &status] { status = calibrate_tool(*args, std::cout, std::cerr); });
}

}  // namespace ostd::commands
