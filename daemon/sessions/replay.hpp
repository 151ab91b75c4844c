#pragma once
// `ostd replay`: a recorded session's poses drawn again by the renderer, as the frame loop
// drew them, to the display, to PNG frames or to a video file — and the "eye view": the
// picture the trainee saw, the display's light laid over the camera's picture through the
// calibrated optics.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <ostream>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "daemon/config/case.hpp"
#include "daemon/model/calibration.hpp"
#include "daemon/sessions/session_file.hpp"
#include "overlay/display.hpp"
#include "overlay/renderer.hpp"

namespace ostd::sessions {

// What the frame loop drew for a recorded frame: the state, the brightness, the case's
// projection from the drawn pose, and with the case's `plan` (null: none) the guidance
// view of the recorded tip, nerve distance and alarm. The frame loop builds its own
// parameters through this, so a replay draws what was shown by construction, and a test
// holds it to that.
overlay::DrawParams recorded_draw_params(const FrameSample& frame,
                                         const model::Calibration& calibration,
                                         const config::CasePlan* plan = nullptr);

// The guidance view of a frame that has guidance, against `plan`: the figures from the
// recorded tip and axis (none when the tip was not seen), the recorded nerve distance
// and the alarm as recorded.
overlay::GuidanceView recorded_guidance_view(const FrameSample& frame,
                                             const GuidanceSample& recorded,
                                             const config::CasePlan& plan);

// The eye view of one picture: `display_rgba` (what the microdisplay showed, RGBA, top row
// first) carried into the camera's picture `camera_bgr` and added to it, as an optical
// see-through display adds its light to the real view. The mapping is the homography the
// calibration gives between display and camera pixels for the plane through
// `plane_point_case` (case frame, mm) facing the case's z axis: exact for what lies in
// that plane (the plan's entry, the jaw's crest), and off by the parallax between eye and
// camera elsewhere. The camera's picture is undistorted first. Returns a BGR picture of
// the camera's size.
cv::Mat eye_view(const cv::Mat& camera_bgr, const cv::Mat& display_rgba,
                 const model::Calibration& calibration, const Eigen::Matrix4d& T_cam_case,
                 const Eigen::Vector3d& plane_point_case);

struct ReplayOptions {
  std::filesystem::path png_dir;     // frame_NNNNNN.png per frame drawn; empty = none
  std::filesystem::path video;       // a Motion-JPEG .avi; empty = none
  bool eye_view = false;             // the pictures written are eye views
  int every = 1;                     // draw every Nth recorded frame
  std::optional<uint64_t> from, to;  // recorded frame numbers, inclusive
  bool paced = false;                // wait out the recorded intervals (to a display)
  // The case frame point whose plane the eye view maps through (the plan's entry).
  Eigen::Vector3d plane_point_case = Eigen::Vector3d::Zero();
  // The case's plan, for the guidance view of frames that recorded one; none: not drawn.
  std::optional<config::CasePlan> plan;
  // When set, called with each picture drawn (recorded frame number, RGBA): for tests.
  std::function<void(uint64_t, const cv::Mat&)> on_picture;
};

struct ReplaySummary {
  uint64_t drawn = 0;
  uint64_t eye_views = 0;               // pictures composited over a recorded camera picture
  uint64_t without_camera_picture = 0;  // eye view asked, none recorded before the frame
};

// Draws the session's frames with `renderer` on `display` (the caller has made it current).
// Throws ostd::Error naming the file that cannot be written, or the session without
// camera pictures when an eye view is asked of it.
ReplaySummary replay_session(const RecordedSession& session, const model::Calibration& calibration,
                             overlay::Display& display, overlay::Renderer& renderer,
                             const ReplayOptions& options, std::ostream& log);

}  // namespace ostd::sessions
