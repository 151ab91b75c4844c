#include <iostream>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "daemon/commands/commands.hpp"
#include "daemon/commands/pose_json.hpp"
#include "daemon/common/error.hpp"
#include "daemon/runtime/frame_loop.hpp"
#include "daemon/runtime/output_devices.hpp"
#include "daemon/runtime/session.hpp"
#include "daemon/tracking/marker_tracker.hpp"

namespace ostd::commands {

int track_command(const TrackArgs& args) {
  try {
    // The checks of every command; the configured calibration itself, as check-config.
    const runtime::Session session = runtime::load_session(
        args.config, runtime::Overrides{args.input}, runtime::CalibrationChoice::kExactly);
    const config::Config& cfg = session.config;
    const model::Calibration& calibration = session.calibration;
    const config::Case& case_file = session.case_description;
    std::unique_ptr<capture::FrameSource> source =
        runtime::open_camera(cfg, calibration, case_file.markers);
    tracking::MarkerTracker tracker(cfg.tracking, calibration.camera, calibration.distortion,
                                    tracking::tracker_options(cfg.tracking), case_file.markers);

    const std::string source_name = source->describe();
    for (int n = 0; args.frames == 0 || n < args.frames; ++n) {
      std::optional<capture::Frame> frame = source->next();
      if (!frame) break;
      if (const std::string problem =
              runtime::frame_size_problem(frame->gray, calibration, source_name);
          !problem.empty()) {
        if (args.json) {
          std::cout << nlohmann::json({{"frame", frame->sequence},
                                       {"t_capture_us", frame->t_capture_us},
                                       {"detected", false},
                                       {"refused", problem}})
                           .dump()
                    << '\n';
        } else {
          std::cout << "frame " << frame->sequence << ": refused: " << problem << '\n';
        }
        continue;
      }
      const tracking::TrackResult r = tracker.track(frame->gray, frame->t_capture_us);
      if (args.json) {
        nlohmann::json line = {
            {"frame", frame->sequence},
            {"t_capture_us", frame->t_capture_us},
            {"detected", r.detected},
            {"marker_ids", r.marker_ids},
            {"T_cam_marker", r.detected ? pose_to_json(r.T_cam_marker) : nlohmann::json()},
        };
        if (r.detected) {
          line["marker_id"] = r.marker_id;
          line["markers_used"] = r.markers_used;
          line["reprojection_error_px"] = r.reprojection_error_px;
          line["ambiguous"] = r.ambiguous;
          line["verified"] = r.verified;
          line["fit_chi2"] = r.fit.chi2;
          line["fit_threshold"] = r.fit.threshold;
          line["other_chi2"] = r.other_chi2 >= 0 ? nlohmann::json(r.other_chi2) : nlohmann::json();
          line["continued"] = r.continued;
        }
        if (frame->T_cam_marker_truth) {
          line["T_cam_marker_truth"] = pose_to_json(*frame->T_cam_marker_truth);
        }
        std::cout << line.dump() << '\n';
      } else if (r.detected) {
        std::cout << "frame " << frame->sequence << ": marker " << r.marker_id << " (of "
                  << r.markers_used << " used) at (" << r.T_cam_marker(0, 3) << ", "
                  << r.T_cam_marker(1, 3) << ", " << r.T_cam_marker(2, 3) << ") mm, reprojection "
                  << r.reprojection_error_px << " px" << (r.ambiguous ? ", ambiguous" : "")
                  << (r.verified ? "" : ", unverified: the pose does not explain the frame")
                  << '\n';
      } else {
        std::cout << "frame " << frame->sequence << ": no marker of the case\n";
      }
    }
    std::cout.flush();
    return 0;
  } catch (const Error& e) {
    std::cerr << "ostd track: " << e.what() << std::endl;
  } catch (const cv::Exception& e) {
    std::cerr << "ostd track: OpenCV: " << e.what() << std::endl;
  } catch (const std::exception& e) {
    std::cerr << "ostd track: " << e.what() << std::endl;
  }
  return 1;
}

}  // namespace ostd::commands
