#include "daemon/bench/independent_experiment.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <ostream>

#include <Eigen/Geometry>
#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>

#include "daemon/bench/accuracy_experiment.hpp"
#include "daemon/bench/sim_frames.hpp"
#include "daemon/model/transform.hpp"

namespace ostd::bench {
namespace {

constexpr double kRadToDeg = 180.0 / std::numbers::pi;

struct Errors {
  double lateral_mm = 0, depth_mm = 0, rotation_deg = 0, normal_deg = 0;
};

Errors errors_of(const Eigen::Matrix4d& T, const Eigen::Matrix4d& truth) {
  Errors e;
  const Eigen::Vector3d d = T.topRightCorner<3, 1>() - truth.topRightCorner<3, 1>();
  e.lateral_mm = std::hypot(d.x(), d.y());
  e.depth_mm = std::abs(d.z());
  e.rotation_deg = model::rotation_angle_deg(T, truth);
  const double c = std::clamp(T.block<3, 1>(0, 2).dot(truth.block<3, 1>(0, 2)), -1.0, 1.0);
  e.normal_deg = std::acos(c) * kRadToDeg;
  return e;
}

// OpenCV on its own: ArUco with sub-pixel corners (its most accurate refinement), then
// both IPPE poses of the square and the one that reprojects best: what a frame alone
// says, with no memory of the frames before.
class OpenCvBestFit {
 public:
  OpenCvBestFit(const WarpedCamera& camera, const PrintedMarker& marker)
      : dictionary_(tracking::dictionary_by_name(marker.dictionary)),
        parameters_(cv::aruco::DetectorParameters::create()),
        K_(camera.intrinsics.fx, camera.intrinsics.skew, camera.intrinsics.cx, 0,
           camera.intrinsics.fy, camera.intrinsics.cy, 0, 0, 1),
        distortion_(camera.distortion.k1, camera.distortion.k2, camera.distortion.p1,
                    camera.distortion.p2, camera.distortion.k3),
        id_(marker.id),
        object_{{-marker.side_mm / 2, marker.side_mm / 2, 0},
                {marker.side_mm / 2, marker.side_mm / 2, 0},
                {marker.side_mm / 2, -marker.side_mm / 2, 0},
                {-marker.side_mm / 2, -marker.side_mm / 2, 0}} {
    parameters_->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
  }
  bool track(const cv::Mat& gray, Eigen::Matrix4d& T) {
    cv::aruco::detectMarkers(gray, dictionary_, corners_, ids_, parameters_);
    const auto it = std::find(ids_.begin(), ids_.end(), id_);
    if (it == ids_.end()) return false;
    cv::Vec3d rvec, tvec;
    if (!cv::solvePnP(object_, corners_[static_cast<std::size_t>(it - ids_.begin())], K_,
                      distortion_, rvec, tvec, false, cv::SOLVEPNP_IPPE_SQUARE)) {
      return false;
    }
    cv::Matx33d R;
    cv::Rodrigues(rvec, R);
    T.setIdentity();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) T(r, c) = R(r, c);
      T(r, 3) = tvec[r];
    }
    return true;
  }

 private:
  cv::Ptr<cv::aruco::Dictionary> dictionary_;
  cv::Ptr<cv::aruco::DetectorParameters> parameters_;
  cv::Matx33d K_;
  cv::Matx<double, 1, 5> distortion_;
  int id_;
  std::vector<cv::Point3d> object_;
  std::vector<std::vector<cv::Point2f>> corners_;
  std::vector<int> ids_;
};

double rms(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x * x;
  return v.empty() ? 0 : std::sqrt(s / static_cast<double>(v.size()));
}

std::string fixed(double v, int decimals) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

}  // namespace

WarpedCamera paper_camera(int width, int height) {
  const CameraSetup setup = scaled_camera(config::SimConfig{}, width, height);
  WarpedCamera c;
  c.width = width;
  c.height = height;
  c.intrinsics = intrinsics_of(setup.sim);
  c.distortion = distortion_of(setup.sim);
  return c;
}

std::vector<IndependentSetup> standard_independent_setups(int frames) {
  std::vector<IndependentSetup> setups;
  IndependentSetup unrelated;
  unrelated.name = "640x480 unrelated";
  unrelated.camera = paper_camera(640, 480);
  unrelated.frames = frames;
  setups.push_back(unrelated);
  IndependentSetup jumps = unrelated;
  jumps.name = "640x480 jumps";
  jumps.sequence = true;
  jumps.sequence_options.frames = frames;
  jumps.seed = 8;
  setups.push_back(jumps);
  IndependentSetup large = unrelated;
  large.name = "1280x720 unrelated";
  large.camera = paper_camera(1280, 720);
  large.imaging.blur_sigma_px = 2 * unrelated.imaging.blur_sigma_px;  // the same optics
  large.seed = 9;
  setups.push_back(large);
  return setups;
}

IndependentResult run_independent(const IndependentSetup& setup,
                                  const config::TrackingConfig& tracking,
                                  const tracking::TrackerOptions& tracker_options) {
  IndependentResult result;
  result.name = setup.name;
  WarpedMarkerRenderer renderer(setup.camera, setup.marker);
  const std::vector<cv::Mat> backgrounds = load_backgrounds(
      opencv_sample_images(), setup.camera.width, setup.camera.height, default_background_names());
  config::TrackingConfig t = tracking;
  t.dictionary = setup.marker.dictionary;
  t.marker_ids = {setup.marker.id};
  t.marker_size_mm = setup.marker.side_mm;
  tracking::MarkerTracker tracker(t, setup.camera.intrinsics, setup.camera.distortion,
                                  tracker_options);
  OpenCvBestFit baseline(setup.camera, setup.marker);

  std::mt19937_64 rng(setup.seed);
  std::vector<SequenceFrame> frames;
  if (setup.sequence) {
    frames = event_sequence(rng, renderer, setup.range, setup.sequence_options);
  } else {
    // 30 fps apart, as a camera delivers them, but each an unrelated pose.
    for (int i = 0; i < setup.frames; ++i) {
      SequenceFrame f;
      f.event = i == 0 ? SequenceEvent::kStart : SequenceEvent::kJump;
      f.t_us = i * 33333;
      f.T_cam_marker = random_marker_pose(rng, renderer, setup.range);
      f.since_previous_visible_us = i == 0 ? 0 : 33333;
      frames.push_back(f);
    }
  }
  cv::Mat gray;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const SequenceFrame& f = frames[i];
    const cv::Mat& background = backgrounds[i % backgrounds.size()];
    FrameOutcome o;
    o.event = f.event;
    o.visible = f.event != SequenceEvent::kHidden;
    o.since_previous_visible_us = f.since_previous_visible_us;
    if (o.visible) {
      renderer.render(f.T_cam_marker, background, setup.imaging, setup.seed * 100000 + i, gray);
    } else {
      background.copyTo(gray);
    }
    const tracking::TrackResult r = tracker.track(gray, f.t_us);
    o.detected = r.detected;
    o.verified = r.verified;
    o.ambiguous = r.ambiguous;
    o.continued = r.continued;
    if (r.detected && o.visible) {
      const Errors e = errors_of(r.T_cam_marker, f.T_cam_marker);
      o.lateral_mm = e.lateral_mm;
      o.depth_mm = e.depth_mm;
      o.rotation_deg = e.rotation_deg;
      o.normal_deg = e.normal_deg;
    }
    Eigen::Matrix4d T;
    o.baseline_detected = baseline.track(gray, T);
    if (o.baseline_detected && o.visible) {
      const Errors e = errors_of(T, f.T_cam_marker);
      o.baseline_lateral_mm = e.lateral_mm;
      o.baseline_depth_mm = e.depth_mm;
      o.baseline_rotation_deg = e.rotation_deg;
      o.baseline_normal_deg = e.normal_deg;
    }
    result.frames.push_back(o);
  }
  return result;
}

void print_independent_table(std::ostream& out, const std::vector<IndependentResult>& results) {
  out << "independent frames: markers texture-mapped onto Debian's opencv-doc photographs "
         "(warped_marker_frames, no code shared with the simulator); ostd tracks the frames "
         "in order as the daemon does, OpenCV (sub-pixel corners, best-fitting IPPE pose) each "
         "frame alone\n";
  out << "drawn = verified and not ambiguous (full intensity); flagged = ambiguous (dimmed) "
         "or unverified (not drawn); gross = drawn but off by > 2 mm or > 2 deg; wrong tilt = "
         "normal > 5 deg off; errors over the frames each pipeline reports a pose for\n";
  char line[400];
  std::snprintf(line, sizeof line, "%-20s %-8s %-7s %-6s %-7s %-5s %-11s %-11s %-10s %-10s\n",
                "set", "pipeline", "marker", "drawn", "flagged", "gross", "lateral mm", "depth mm",
                "normal deg", "wrong tilt");
  out << line;
  std::snprintf(line, sizeof line, "%-20s %-8s %-7s %-6s %-7s %-5s %-11s %-11s %-10s %-10s\n", "",
                "", "frames", "", "", "", "RMS p95", "RMS p95", "p95 max", "");
  out << line;
  for (const IndependentResult& r : results) {
    for (int pipeline = 0; pipeline < 2; ++pipeline) {
      int visible = 0, drawn = 0, flagged = 0, gross = 0, wrong_tilt = 0;
      std::vector<double> lateral, depth, normal;
      for (const FrameOutcome& f : r.frames) {
        if (!f.visible) continue;
        ++visible;
        const bool ours = pipeline == 0;
        const bool has_pose = ours ? f.detected && f.verified : f.baseline_detected;
        if (!has_pose) {
          if (ours && f.detected) ++flagged;
          continue;
        }
        const bool shown = ours ? f.confident() : true;
        drawn += shown;
        flagged += !shown;
        const double lat = ours ? f.lateral_mm : f.baseline_lateral_mm;
        const double dep = ours ? f.depth_mm : f.baseline_depth_mm;
        const double rot = ours ? f.rotation_deg : f.baseline_rotation_deg;
        const double nor = ours ? f.normal_deg : f.baseline_normal_deg;
        lateral.push_back(lat);
        depth.push_back(dep);
        normal.push_back(nor);
        if (shown && (std::hypot(lat, dep) > kGrossMm || rot > kGrossDeg)) ++gross;
        if (nor > kWrongTiltDeg) ++wrong_tilt;
      }
      const Stats n = stats_of(normal);
      const Stats l = stats_of(lateral), d = stats_of(depth);
      std::snprintf(line, sizeof line, "%-20s %-8s %-7d %-6d %-7d %-5d %-11s %-11s %-10s %-10d\n",
                    pipeline == 0 ? r.name.c_str() : "", pipeline == 0 ? "ostd" : "opencv", visible,
                    drawn, flagged, gross, (fixed(rms(lateral), 3) + " " + fixed(l.p95, 3)).c_str(),
                    (fixed(rms(depth), 3) + " " + fixed(d.p95, 3)).c_str(),
                    (fixed(n.p95, 2) + " " + fixed(n.max, 2)).c_str(), wrong_tilt);
      out << line;
    }
    // How the motion model judged the sequence's events.
    int breaks = 0, breaks_seen = 0, smooth = 0, smooth_continued = 0;
    for (const FrameOutcome& f : r.frames) {
      if (!f.visible || !f.detected) continue;
      const bool must_break = f.event == SequenceEvent::kJump ||
                              f.event == SequenceEvent::kUncoveredElsewhere ||
                              f.event == SequenceEvent::kStart;
      if (must_break) {
        ++breaks;
        breaks_seen += !f.continued;
      } else if (f.event == SequenceEvent::kSmooth) {
        ++smooth;
        smooth_continued += f.continued;
      }
    }
    out << "  " << r.name << ": the motion model started afresh at " << breaks_seen << " of "
        << breaks << " jumps";
    if (smooth > 0) {
      out << " and continued " << smooth_continued << " of " << smooth << " smooth frames";
    }
    out << '\n';
  }
}

}  // namespace ostd::bench
