#include "daemon/sessions/replay.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <string>
#include <thread>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <Eigen/LU>

#include "daemon/common/error.hpp"
#include "daemon/guidance/guidance.hpp"
#include "daemon/model/camera.hpp"

namespace ostd::sessions {

overlay::GuidanceView recorded_guidance_view(const FrameSample& frame,
                                             const GuidanceSample& recorded,
                                             const config::CasePlan& plan) {
  const Eigen::Vector3d entry(plan.entry_mm[0], plan.entry_mm[1], plan.entry_mm[2]);
  const Eigen::Vector3d apex(plan.apex_mm[0], plan.apex_mm[1], plan.apex_mm[2]);
  overlay::GuidanceView view;
  view.plan_axis = (apex - entry).normalized();
  view.planned_depth_mm = (apex - entry).norm();
  view.alarm = recorded.alarm;
  view.tool_seen = frame.tip_case_mm && frame.axis_case;
  if (!view.tool_seen) return view;
  view.tip_mm = *frame.tip_case_mm;
  view.direction = *frame.axis_case;
  // The figures against the plan again from the recorded tip: the same arithmetic as the
  // live ones; the nerve's distance as recorded, since a replay has no mesh to measure.
  guidance::Figures f = guidance::plan_figures(plan, {view.tip_mm, view.direction});
  guidance::set_nerve_distance(f, plan, recorded.nerve_mm);
  view.lateral_offset_mm = f.lateral_offset_mm;
  view.tilt = f.tilt;
  view.angle_deg = f.angle_deg;
  view.depth_mm = f.depth_mm;
  view.depth_remaining_mm = f.depth_remaining_mm;
  view.nerve_distance_mm = f.nerve_distance_mm;
  view.band = static_cast<overlay::GuidanceBand>(f.band);
  return view;
}

overlay::DrawParams recorded_draw_params(const FrameSample& frame,
                                         const model::Calibration& calibration,
                                         const config::CasePlan* plan) {
  overlay::DrawParams params;
  params.brightness = frame.brightness;
  switch (frame.jaw.state) {
    case BodyState::kTracking:
      params.state = overlay::TrackingState::kTracking;
      break;
    case BodyState::kLowConfidence:
      params.state = overlay::TrackingState::kLowConfidence;
      break;
    case BodyState::kLost:
      params.state = overlay::TrackingState::kLost;
      break;
    case BodyState::kNoCamera:
      params.state = overlay::TrackingState::kNoCamera;
      break;
  }
  const bool drawn = params.state == overlay::TrackingState::kTracking ||
                     params.state == overlay::TrackingState::kLowConfidence;
  if (drawn && frame.T_cam_case_drawn)
    params.P_display_marker = model::display_projection(calibration, *frame.T_cam_case_drawn);
  else if (drawn)
    params.state = overlay::TrackingState::kLost;  // a drawn state without its pose
  if (plan != nullptr && frame.guidance)
    params.guidance = recorded_guidance_view(frame, *frame.guidance, *plan);
  return params;
}

cv::Mat eye_view(const cv::Mat& camera_bgr, const cv::Mat& display_rgba,
                 const model::Calibration& calibration, const Eigen::Matrix4d& T_cam_case,
                 const Eigen::Vector3d& plane_point_case) {
  // Points of the plane: X = o + a·x̂ + b·ŷ of the case frame, i.e. [x̂ ŷ o; 0 0 1]·(a, b, 1).
  Eigen::Matrix<double, 4, 3> plane = Eigen::Matrix<double, 4, 3>::Zero();
  plane(0, 0) = 1;
  plane(1, 1) = 1;
  plane.block<3, 1>(0, 2) = plane_point_case;
  plane(3, 2) = 1;
  const Eigen::Matrix3d H_display = model::display_projection(calibration, T_cam_case) * plane;
  const Eigen::Matrix3d H_camera =
      model::perspective_matrix(calibration.camera, T_cam_case) * plane;
  const Eigen::Matrix3d H = H_camera * H_display.inverse();  // camera px ← display px

  cv::Mat undistorted;
  const model::Distortion& d = calibration.distortion;
  cv::Matx33d K;
  cv::eigen2cv(calibration.camera.K(), K);
  cv::undistort(camera_bgr, undistorted, K, cv::Vec<double, 5>(d.k1, d.k2, d.p1, d.p2, d.k3));

  cv::Mat display_bgr, light;
  cv::cvtColor(display_rgba, display_bgr, cv::COLOR_RGBA2BGR);
  cv::Matx33d H_cv;
  cv::eigen2cv(H, H_cv);
  cv::warpPerspective(display_bgr, light, H_cv, undistorted.size(), cv::INTER_LINEAR,
                      cv::BORDER_CONSTANT, cv::Scalar::all(0));
  cv::Mat out;
  cv::add(undistorted, light, out);  // saturating: the display's light on the real view
  return out;
}

namespace {

// The video's frame rate: the recorded one.
double recorded_fps(const RecordedSession& session) {
  const int64_t median = median_frame_interval_us(session);
  return median > 0 ? std::clamp(1e6 / static_cast<double>(median), 1.0, 120.0) : 30.0;
}

// The newest camera picture recorded at or before `frame`, decoded; kept while it serves.
class PictureCache {
 public:
  explicit PictureCache(const RecordedSession& session) : session_(session) {}
  const cv::Mat* at(uint64_t frame) {
    const auto& frames = session_.picture_frames;
    auto it = std::upper_bound(frames.begin(), frames.end(), frame);
    if (it == frames.begin()) return nullptr;
    const uint64_t picture = *--it;
    if (!loaded_ || picture != frame_) {
      const std::vector<unsigned char> jpeg = read_picture(session_.file, picture);
      picture_ = jpeg.empty() ? cv::Mat() : cv::imdecode(jpeg, cv::IMREAD_COLOR);
      if (picture_.empty())
        throw Error(session_.file.string() + ": the camera picture of frame " +
                    std::to_string(picture) + " is not a JPEG");
      frame_ = picture;
      loaded_ = true;
    }
    return &picture_;
  }

 private:
  const RecordedSession& session_;
  cv::Mat picture_;
  uint64_t frame_ = 0;
  bool loaded_ = false;
};

}  // namespace

ReplaySummary replay_session(const RecordedSession& session, const model::Calibration& calibration,
                             overlay::Display& display, overlay::Renderer& renderer,
                             const ReplayOptions& options, std::ostream& log) {
  if (options.eye_view && session.picture_frames.empty())
    throw Error(session.file.string() +
                ": no camera pictures were recorded in this session (session.picture_every = "
                "0), so there is no eye view to make");
  if (!options.png_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(options.png_dir, ec);
    if (ec) throw Error(options.png_dir.string() + ": cannot make the folder: " + ec.message());
  }
  cv::VideoWriter video;
  PictureCache pictures(session);
  ReplaySummary summary;
  const int every = std::max(1, options.every);
  int64_t previous_t = 0;
  auto previous_wall = std::chrono::steady_clock::now();
  uint64_t index = 0;
  // What the display said while the camera was down: the newest "no-camera" event's text,
  // until a "camera" event; events are in time order, each before its frame.
  std::size_t next_event = 0;
  std::string down_message;
  for (const FrameSample& frame : session.frames) {
    for (; next_event < session.events.size() && session.events[next_event].frame <= frame.frame;
         ++next_event) {
      const SessionEvent& e = session.events[next_event];
      if (e.kind == "no-camera") down_message = e.detail;
      if (e.kind == "camera") down_message.clear();
    }
    if (options.from && frame.frame < *options.from) continue;
    if (options.to && frame.frame > *options.to) break;
    if (index++ % static_cast<uint64_t>(every) != 0) continue;
    if (options.paced && previous_t != 0) {
      const auto due = previous_wall + std::chrono::microseconds(frame.t_capture_us - previous_t);
      std::this_thread::sleep_until(due);
    }
    previous_t = frame.t_capture_us;
    previous_wall = std::chrono::steady_clock::now();

    overlay::DrawParams params =
        recorded_draw_params(frame, calibration, options.plan ? &*options.plan : nullptr);
    if (frame.jaw.state == BodyState::kNoCamera) params.message = down_message;
    renderer.draw(params);
    display.present();
    ++summary.drawn;
    if (options.png_dir.empty() && options.video.empty() && !options.on_picture) continue;
    cv::Mat rgba = display.read_pixels();
    cv::Mat picture;  // BGR, for the files
    if (options.eye_view) {
      const cv::Mat* camera = pictures.at(frame.frame);
      const std::optional<Eigen::Matrix4d>& T = frame.T_cam_case_drawn;
      if (camera == nullptr) {
        ++summary.without_camera_picture;
        continue;
      }
      if (T) {
        picture = eye_view(*camera, rgba, calibration, *T, options.plane_point_case);
      } else {
        // Nothing of the case drawn: what the display showed is only the indicator, laid
        // over the camera's picture where the display's corner is.
        picture = camera->clone();
      }
      ++summary.eye_views;
      cv::Mat as_rgba;
      cv::cvtColor(picture, as_rgba, cv::COLOR_BGR2RGBA);
      if (options.on_picture) options.on_picture(frame.frame, as_rgba);
    } else {
      if (options.on_picture) options.on_picture(frame.frame, rgba);
      cv::cvtColor(rgba, picture, cv::COLOR_RGBA2BGR);
    }
    if (!options.png_dir.empty()) {
      std::array<char, 32> name{};
      std::snprintf(name.data(), name.size(), "frame_%06llu.png",
                    static_cast<unsigned long long>(frame.frame));
      const auto file = options.png_dir / name.data();
      if (!cv::imwrite(file.string(), picture)) throw Error(file.string() + ": cannot write");
    }
    if (!options.video.empty()) {
      if (!video.isOpened()) {
        video.open(options.video.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'),
                   recorded_fps(session), picture.size());
        if (!video.isOpened())
          throw Error(options.video.string() +
                      ": cannot write the video (a Motion-JPEG .avi is what is written)");
      }
      video.write(picture);
    }
  }
  if (summary.without_camera_picture > 0)
    log << "ostd replay: " << summary.without_camera_picture
        << " frames before the first camera picture were left out of the eye view\n";
  return summary;
}

}  // namespace ostd::sessions
