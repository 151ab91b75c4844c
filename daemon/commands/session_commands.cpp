#include "daemon/commands/session_commands.hpp"

#include <iostream>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "daemon/calibration/calibration_store.hpp"
#include "daemon/common/error.hpp"
#include "daemon/guidance/guidance.hpp"
#include "daemon/runtime/output_devices.hpp"
#include "daemon/runtime/service_runtime.hpp"
#include "daemon/runtime/session.hpp"
#include "daemon/sessions/replay.hpp"
#include "daemon/sessions/report.hpp"
#include "daemon/sessions/session_file.hpp"

namespace ostd::commands {
namespace {

struct ReplayArgs {
  std::string config = runtime::default_config_path().string();
  std::string session;
  std::string png_dir, video;
  bool eye_view = false;
  bool to_display = false;
  int every = 1;
  int64_t from = -1, to = -1;
};

// The calibration the session was recorded with, from the store of the configured
// calibration file; the configured one, with a warning, when the store no longer has it.
model::Calibration recorded_calibration(const sessions::RecordedSession& recorded,
                                        const runtime::Session& session, std::ostream& log) {
  const auto id = recorded.info_value(sessions::kInfoCalibrationId);
  if (id && !id->empty() && *id != "current") {
    try {
      const calibration::CalibrationStore store(session.config.calibration_file);
      return store.show(*id).entry.record.calibration;
    } catch (const Error& e) {
      log << "ostd replay: the session's calibration " << *id << " is not in the store any more ("
          << e.what() << "); drawing with " << session.config.calibration_file.string() << "\n";
    }
  }
  return session.calibration;
}

// A warning when the case the config names is not the file the session was recorded with.
void check_case(const sessions::RecordedSession& recorded, const runtime::Session& session,
                std::ostream& log) {
  const auto version = recorded.info_value(sessions::kInfoCaseVersion);
  const std::string now = runtime::file_version(session.case_description.file);
  if (version && *version != now)
    log << "ostd replay: " << session.case_description.file.string()
        << " is not the case file the session was recorded with (version " << *version << ", now "
        << now << "); drawing it as it is now\n";
}

int replay_command(const ReplayArgs& args) {
  const sessions::RecordedSession recorded = sessions::read_session(args.session);
  runtime::Session session = runtime::load_session(args.config);
  check_case(recorded, session, std::cerr);
  const model::Calibration calibration = recorded_calibration(recorded, session, std::cerr);

  sessions::ReplayOptions options;
  options.png_dir = args.png_dir;
  options.video = args.video;
  options.eye_view = args.eye_view;
  options.every = args.every;
  if (args.from >= 0) options.from = static_cast<uint64_t>(args.from);
  if (args.to >= 0) options.to = static_cast<uint64_t>(args.to);
  if (session.case_description.plan) {
    const auto& e = session.case_description.plan->entry_mm;
    options.plane_point_case = Eigen::Vector3d(e[0], e[1], e[2]);
    options.plan = session.case_description.plan;
  }
  config::DisplayConfig display_config = session.config.display;
  if (args.to_display) {
    options.paced = true;
  } else {
    if (options.png_dir.empty() && options.video.empty())
      throw Error("give --png DIR, --video FILE.avi or --display: where the replay goes");
    display_config.backend = "offscreen";  // the pictures are wanted in files
  }
  std::unique_ptr<overlay::Display> display = runtime::open_display(display_config, calibration);
  overlay::Renderer renderer(*display, session.scene, session.volume);
  display->make_current();
  const sessions::ReplaySummary s =
      sessions::replay_session(recorded, calibration, *display, renderer, options, std::cerr);
  std::cout << "ostd replay: " << s.drawn << " of " << recorded.frames.size() << " frames drawn";
  if (args.eye_view) std::cout << ", " << s.eye_views << " eye views";
  if (!args.png_dir.empty()) std::cout << ", PNG frames in " << args.png_dir;
  if (!args.video.empty()) std::cout << ", video " << args.video;
  std::cout << std::endl;
  return 0;
}

struct ReportArgs {
  std::string config = runtime::default_config_path().string();
  std::string session;
  std::string out;
};

// The nerve's distance of the report is the live one recorded; the hole is found again
// from the recorded tip positions, against the plan of the case the config names.
int report_command(const ReportArgs& args) {
  const sessions::RecordedSession recorded = sessions::read_session(args.session);
  const runtime::Session session = runtime::load_session(args.config);
  check_case(recorded, session, std::cerr);
  sessions::ReportInput in;
  in.session = &recorded;
  in.figures = sessions::session_figures(recorded);
  in.case_name = session.case_description.name;
  in.trainee = recorded.info_value(sessions::kInfoTrainee).value_or("");
  const std::optional<config::CasePlan>& plan = session.case_description.plan;
  if (plan) {
    in.safety_margin_mm = plan->safety_margin_mm;
    std::vector<Eigen::Vector3d> tips;
    for (const sessions::FrameSample& f : recorded.frames)
      if (f.tip_case_mm && f.jaw.T_cam_body && f.tool.T_cam_body) tips.push_back(*f.tip_case_mm);
    std::string why;
    if (const std::optional<guidance::Hole> hole = guidance::find_hole(*plan, tips, &why)) {
      const guidance::Deviation d = guidance::deviation_of(*plan, *hole);
      in.hole = sessions::HoleFigures{d.entry_mm, d.apex_mm, d.angle_deg, d.depth_error_mm};
    } else {
      std::cerr << "ostd report: no hole to measure: " << why << "\n";
    }
  } else {
    std::cerr << "ostd report: the case " << session.case_description.file.string()
              << " has no [plan]: no hole to measure against it\n";
  }
  sessions::write_report(in, args.out);
  std::cout << "ostd report: " << args.out << " (figures in its .json and .csv)" << std::endl;
  return 0;
}

}  // namespace

void add_session_commands(CLI::App& app, int& status) {
  auto args = std::make_shared<ReplayArgs>();
  CLI::App* replay = app.add_subcommand(
      "replay", "Draw a recorded session again: to PNG frames, a video, or the display");
  replay->add_option("SESSION", args->session, "A session file (.sqlite) that ostd run recorded")
      ->required()
      ->check(CLI::ExistingFile);
  replay->add_option("--config", args->config, "Configuration file: the case and calibration")
      ->capture_default_str();
  replay->add_option("--png", args->png_dir, "Write frame_NNNNNN.png per frame into this folder");
  replay->add_option("--video", args->video, "Write a Motion-JPEG video (.avi)");
  replay->add_flag("--eye-view", args->eye_view,
                   "The display's light laid over the recorded camera pictures: what the "
                   "trainee saw");
  replay->add_flag("--display", args->to_display,
                   "Show it on the configured display at the recorded pace");
  replay->add_option("--every", args->every, "Draw every Nth frame")->check(CLI::PositiveNumber);
  replay->add_option("--from", args->from, "First recorded frame")->check(CLI::NonNegativeNumber);
  replay->add_option("--to", args->to, "Last recorded frame")->check(CLI::NonNegativeNumber);
  replay->callback([args, &status] {
    try {
      status = replay_command(*args);
    } catch (const std::exception& e) {
      std::cerr << "ostd replay: " << e.what() << std::endl;
      status = 1;
    }
  });

  auto report_args = std::make_shared<ReportArgs>();
  CLI::App* report = app.add_subcommand(
      "report", "The instructor's report of a recorded session: a PDF or PNG page and its figures");
  report->add_option("SESSION", report_args->session, "A session file (.sqlite)")
      ->required()
      ->check(CLI::ExistingFile);
  report->add_option("--config", report_args->config, "Configuration file: the case and its plan")
      ->capture_default_str();
  report->add_option("--out", report_args->out, "The page: FILE.pdf or FILE.png")->required();
  report->callback([report_args, &status] {
    try {
      status = report_command(*report_args);
    } catch (const std::exception& e) {
      std::cerr << "ostd report: " << e.what() << std::endl;
      status = 1;
    }
  });
}

}  // namespace ostd::commands
