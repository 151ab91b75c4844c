#include "daemon/bench/tracking_benchmark.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <numbers>
#include <ostream>

#include <apriltag/apriltag.h>
#include <apriltag/apriltag_pose.h>
#include <apriltag/tag36h11.h>
#include <Eigen/Geometry>
#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/bench/independent_experiment.hpp"
#include "daemon/bench/warped_marker_frames.hpp"
#include "daemon/capture/sim_source.hpp"
#include "daemon/common/error.hpp"
#include "daemon/model/transform.hpp"
#include "daemon/tracking/marker_tracker.hpp"
#include "daemon/tracking/pose_filter.hpp"

namespace ostd::bench {
namespace {

// AprilTag's detector only knows AprilTag families, so all pipelines see a tag36h11
// marker (OpenCV's DICT_APRILTAG_36h11 holds the same codes): one frame set for all.
constexpr const char* kDictionary = "DICT_APRILTAG_36h11";
constexpr int kMarkerId = 0;
// AprilTag's pose frame for this tag is the marker frame turned half a turn about its y
// axis (x and z reversed, measured against the sim's truth): R_marker = R_tag·diag(these).
constexpr double kTagToMarker[3] = {-1.0, 1.0, -1.0};

using Clock = std::chrono::steady_clock;
double us_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
}

// One frame's outcome of a pipeline: stage times (µs) and the pose, if found.
struct Sample {
  double detect = 0, refine = 0, pose = 0, filter = 0;
  bool detected = false;
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
};

Eigen::Matrix4d from_rvec_tvec(const cv::Vec3d& rvec, const cv::Vec3d& tvec) {
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T(r, c) = R(r, c);
    T(r, 3) = tvec[r];
  }
  return T;
}

// OpenCV as its tutorial has it: default DetectorParameters (no corner refinement) on
// the full frame, then solvePnP's default SOLVEPNP_ITERATIVE with the camera matrix.
class OpenCvDefault {
 public:
  OpenCvDefault(const config::SimConfig& sim, double side)
      : dictionary_(tracking::dictionary_by_name(kDictionary)),
        parameters_(cv::aruco::DetectorParameters::create()),
        K_(sim.intrinsics[0], sim.intrinsics[1], sim.intrinsics[2], 0, sim.intrinsics[3],
           sim.intrinsics[4], 0, 0, 1),
        object_{{-side / 2, side / 2, 0},
                {side / 2, side / 2, 0},
                {side / 2, -side / 2, 0},
                {-side / 2, -side / 2, 0}} {}
  Sample run(const cv::Mat& gray) {
    Sample s;
    const auto t0 = Clock::now();
    cv::aruco::detectMarkers(gray, dictionary_, corners_, ids_, parameters_);
    s.detect = us_since(t0);
    const auto it = std::find(ids_.begin(), ids_.end(), kMarkerId);
    if (it == ids_.end()) return s;
    const auto t1 = Clock::now();
    cv::Vec3d rvec, tvec;
    s.detected = cv::solvePnP(object_, corners_[static_cast<std::size_t>(it - ids_.begin())], K_,
                              cv::noArray(), rvec, tvec);
    s.pose = us_since(t1);
    if (s.detected) s.T = from_rvec_tvec(rvec, tvec);
    return s;
  }

 private:
  cv::Ptr<cv::aruco::Dictionary> dictionary_;
  cv::Ptr<cv::aruco::DetectorParameters> parameters_;
  cv::Matx33d K_;
  std::vector<cv::Point3d> object_;
  std::vector<std::vector<cv::Point2f>> corners_;
  std::vector<int> ids_;
};

// AprilTag 3 with the settings of its examples (quad_decimate 2, one thread, edge
// refinement on) and its own pose (estimate_tag_pose: homography, then orthogonal
// iteration over the two ambiguous poses).
class AprilTag3 {
 public:
  AprilTag3(const config::SimConfig& sim, double side)
      : detector_(apriltag_detector_create()), family_(tag36h11_create()), side_(side) {
    apriltag_detector_add_family(detector_, family_);
    detector_->quad_decimate = 2.0f;
    detector_->nthreads = 1;
    fx_ = sim.intrinsics[0];
    cx_ = sim.intrinsics[2];
    fy_ = sim.intrinsics[3];
    cy_ = sim.intrinsics[4];
  }
  ~AprilTag3() {
    apriltag_detector_destroy(detector_);
    tag36h11_destroy(family_);
  }
  AprilTag3(const AprilTag3&) = delete;
  AprilTag3& operator=(const AprilTag3&) = delete;

  Sample run(const cv::Mat& gray) {
    Sample s;
    image_u8_t image{gray.cols, gray.rows, static_cast<int32_t>(gray.step[0]),
                     const_cast<uint8_t*>(gray.ptr<uint8_t>(0))};
    const auto t0 = Clock::now();
    zarray_t* detections = apriltag_detector_detect(detector_, &image);
    s.detect = us_since(t0);
    for (int i = 0; i < zarray_size(detections); ++i) {
      apriltag_detection_t* d = nullptr;
      zarray_get(detections, i, &d);
      if (d->id != kMarkerId) continue;
      const auto t1 = Clock::now();
      apriltag_detection_info_t info{d, side_, fx_, fy_, cx_, cy_};
      apriltag_pose_t pose;
      estimate_tag_pose(&info, &pose);
      s.pose = us_since(t1);
      Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) T(r, c) = MATD_EL(pose.R, r, c) * kTagToMarker[c];
        T(r, 3) = MATD_EL(pose.t, r, 0);
      }
      // Debian's libapriltag does not export matd_destroy; a matd_t is one calloc'd block
      // with its elements inline (matd.h), which is what matd_destroy frees.
      std::free(pose.R);
      std::free(pose.t);
      s.T = T;
      s.detected = true;
      break;
    }
    apriltag_detections_destroy(detections);
    return s;
  }

 private:
  apriltag_detector_t* detector_;
  apriltag_family_t* family_;
  double side_;
  double fx_ = 0, fy_ = 0, cx_ = 0, cy_ = 0;
};

StageStats stage_stats(std::vector<double> v) {
  StageStats s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  const auto at = [&](double q) {
    const std::size_t k = static_cast<std::size_t>(std::ceil(q * static_cast<double>(v.size())));
    return v[std::min(v.size() - 1, k == 0 ? 0 : k - 1)];
  };
  s.p50_us = at(0.50);
  s.p99_us = at(0.99);
  return s;
}

struct Collector {
  PipelineResult result;
  std::vector<double> convert, detect, refine, pose, filter, total, lateral, depth, rotation;
  void add(double convert_us, const Sample& s, const Eigen::Matrix4d& truth) {
    ++result.frames;
    convert.push_back(convert_us);
    detect.push_back(s.detect);
    refine.push_back(s.refine);
    pose.push_back(s.pose);
    filter.push_back(s.filter);
    total.push_back(convert_us + s.detect + s.refine + s.pose + s.filter);
    if (!s.detected) return;
    ++result.detected;
    const Eigen::Vector3d d = s.T.topRightCorner<3, 1>() - truth.topRightCorner<3, 1>();
    lateral.push_back(std::hypot(d.x(), d.y()));
    depth.push_back(std::abs(d.z()));
    rotation.push_back(model::rotation_angle_deg(s.T, truth));
  }
  PipelineResult finish() {
    result.convert = stage_stats(convert);
    result.detect = stage_stats(detect);
    result.refine = stage_stats(refine);
    result.pose = stage_stats(pose);
    result.filter = stage_stats(filter);
    result.total = stage_stats(total);
    result.lateral_mm = stats_of(lateral);
    result.depth_mm = stats_of(depth);
    result.rotation_deg = stats_of(rotation);
    return result;
  }
};

std::string fixed(double v, int decimals) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

}  // namespace

TrackingBenchmarkOptions default_tracking_benchmark(const config::Config& config, int frames) {
  TrackingBenchmarkOptions o;
  o.sim = config.sim;
  o.marker_size_mm = config.tracking.marker_size_mm;
  o.cameras = {scaled_camera(config.sim, 640, 480), scaled_camera(config.sim, 1280, 720)};
  o.condition = {"noise", config.sim.noise_sigma, config.sim.blur_sigma_px, 0.0, 1.0, 0.0};
  o.frames = frames;
  o.tracker = tracking::tracker_options(config.tracking);
  o.filter = tracking::filter_options(config.filter);
  o.fps = config.camera.fps;
  return o;
}

std::vector<PipelineResult> run_tracking_benchmark(const TrackingBenchmarkOptions& o) {
  if (o.frames < 1) throw Error("bench tracking: --frames must be at least 1");
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  std::vector<PipelineResult> rows;
  config::TrackingConfig tracking;
  tracking.dictionary = kDictionary;
  tracking.marker_ids = {kMarkerId};
  tracking.marker_size_mm = o.marker_size_mm;
  const std::vector<int> sweep = capture::xy_table_sweep(o.sim.steps);
  try {
    for (const CameraSetup& camera : o.cameras) {
      ConditionedSim sim(camera, tracking);
      // The daemon's tracker as configured ([tracking] roi_search, detect_scale), and the
      // same on whole frames at full size, to show what the search window and the reduced
      // image buy.
      tracking::MarkerTracker ours(tracking, intrinsics_of(camera.sim), distortion_of(camera.sim),
                                   o.tracker);
      tracking::TrackerOptions full_frame = o.tracker;
      full_frame.roi_search = false;
      full_frame.detect_scale = 1.0;
      tracking::MarkerTracker ours_full(tracking, intrinsics_of(camera.sim),
                                        distortion_of(camera.sim), full_frame);
      tracking::PoseFilter filter(o.filter);
      tracking::PoseFilter filter_full(o.filter);
      int64_t t_frame_us = 0;  // the frames' capture times at the camera's rate
      OpenCvDefault opencv(camera.sim, o.marker_size_mm);
      AprilTag3 apriltag(camera.sim, o.marker_size_mm);

      const auto tracker_run = [&t_frame_us, &o](tracking::MarkerTracker& t,
                                                 tracking::PoseFilter& f) {
        return [&t, &f, &t_frame_us, &o](const cv::Mat& gray) {
          Sample s;
          const auto t0 = Clock::now();
          const tracking::TrackResult r = t.track(gray, t_frame_us);
          const double total = us_since(t0);
          // The daemon's next stage: the pose filter and its prediction to display time.
          const auto t_filter = Clock::now();
          if (r.detected) {
            f.update(r.T_cam_marker, t_frame_us);
            (void)f.predict(t_frame_us + static_cast<int64_t>(o.prediction_ms * 1000));
          }
          s.filter = us_since(t_filter);
          // The tracker's own clock has µs steps; the wall time of the call is split
          // in its proportions so that the stages add up to what the call cost.
          const double inner = static_cast<double>(r.detect_us + r.pose_us);
          const double scale = inner > 0 ? total / inner : 1.0;
          s.refine = scale * static_cast<double>(r.refine_us);
          s.detect = scale * static_cast<double>(r.detect_us - r.refine_us);
          s.pose = total - s.detect - s.refine;
          s.detected = r.detected;
          s.T = r.T_cam_marker;
          return s;
        };
      };
      struct Pipeline {
        std::string name;
        std::function<Sample(const cv::Mat&)> run;
        Collector collected;
      };
      std::vector<Pipeline> pipelines;
      pipelines.push_back({"ostd", tracker_run(ours, filter), {}});
      pipelines.push_back({"ostd full-frame", tracker_run(ours_full, filter_full), {}});
      pipelines.push_back({"opencv-default", [&](const cv::Mat& g) { return opencv.run(g); }, {}});
      pipelines.push_back({"apriltag3", [&](const cv::Mat& g) { return apriltag.run(g); }, {}});

      cv::Mat gray, yuyv(camera.height, camera.width, CV_8UC2), converted;
      std::vector<cv::Mat> planes(2);
      // A short warm-up so that first-touch allocations and cold caches are not timed.
      const int warmup = std::min(5, o.frames);
      for (int n = -warmup; n < o.frames; ++n) {
        const int index = std::max(0, n);
        const int step = sweep[static_cast<std::size_t>(index) * sweep.size() /
                               static_cast<std::size_t>(o.frames)];
        sim.frame(step, o.condition, (static_cast<uint64_t>(o.sim.seed) << 32) + index, gray);
        // The camera's YUYV as V4L2 delivers it: luma interleaved with neutral chroma.
        planes[0] = gray;
        planes[1] = cv::Mat(gray.size(), CV_8U, cv::Scalar(128));
        cv::merge(planes, yuyv);
        const Eigen::Matrix4d truth = sim.pose(step);
        t_frame_us = static_cast<int64_t>((n + warmup) * 1e6 / o.fps);
        for (Pipeline& p : pipelines) {
          const auto t0 = Clock::now();
          cv::cvtColor(yuyv, converted, cv::COLOR_YUV2GRAY_YUYV);
          const double convert_us = us_since(t0);
          const Sample s = p.run(converted);
          if (n >= 0) p.collected.add(convert_us, s, truth);
        }
      }
      for (Pipeline& p : pipelines) {
        p.collected.result.camera = camera.name;
        p.collected.result.pipeline = p.name;
        rows.push_back(p.collected.finish());
      }
    }
  } catch (...) {
    cv::setNumThreads(threads);
    throw;
  }
  cv::setNumThreads(threads);
  return rows;
}

std::vector<ClutterResult> run_clutter_benchmark(const TrackingBenchmarkOptions& o, int frames) {
  if (frames < 1) throw Error("bench tracking: --frames must be at least 1");
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  std::vector<ClutterResult> rows;
  config::TrackingConfig tracking;
  tracking.dictionary = kDictionary;
  tracking.marker_ids = {kMarkerId};
  tracking.marker_size_mm = o.marker_size_mm;
  try {
    for (const CameraSetup& camera : o.cameras) {
      const WarpedCamera warped = paper_camera(camera.width, camera.height);
      PrintedMarker marker;
      marker.dictionary = kDictionary;
      marker.id = kMarkerId;
      marker.side_mm = o.marker_size_mm;
      WarpedMarkerRenderer renderer(warped, marker);
      const std::vector<cv::Mat> backgrounds = load_backgrounds(
          opencv_sample_images(), camera.width, camera.height, default_background_names());
      WarpedImaging imaging;
      imaging.blur_sigma_px = o.condition.defocus_sigma_px * camera.width / 640.0;
      imaging.noise_sigma = o.condition.noise_sigma;
      std::mt19937_64 rng(o.sim.seed);
      tracking::MarkerTracker tracker(tracking, warped.intrinsics, warped.distortion, o.tracker);
      OpenCvDefault opencv(camera.sim, o.marker_size_mm);
      ClutterResult r;
      r.camera = camera.name;
      std::vector<double> reacquisition, window, no_marker, baseline;
      struct SplitSamples {
        std::vector<double> search, refine, pose;
      } reacquisition_split, window_split, no_marker_split;
      const auto period_us = static_cast<int64_t>(1e6 / o.fps);
      int64_t t_us = 0;
      const auto timed = [&](const cv::Mat& gray, std::vector<double>* into, SplitSamples* split) {
        t_us += period_us;
        const auto t0 = Clock::now();
        const tracking::TrackResult result = tracker.track(gray, t_us);
        if (into != nullptr) into->push_back(us_since(t0));
        if (split != nullptr) {
          split->search.push_back(static_cast<double>(result.detect_us - result.refine_us));
          split->refine.push_back(static_cast<double>(result.refine_us));
          split->pose.push_back(static_cast<double>(result.pose_us));
        }
        return result.detected && result.verified;
      };
      cv::Mat gray, empty;
      for (int n = -1; n < frames; ++n) {  // frame −1 warms up, untimed
        const cv::Mat& background =
            backgrounds[static_cast<std::size_t>(n + 1) % backgrounds.size()];
        renderer.render(random_marker_pose(rng, renderer, PoseRange{}), background, imaging,
                        static_cast<uint64_t>(static_cast<int64_t>(n) + 1), gray);
        const bool timing = n >= 0;
        // The marker gone for a few frames: the photograph alone, through the same blur
        // and noise as the frames with the marker (the card far outside the view).
        Eigen::Matrix4d away = Eigen::Matrix4d::Identity();
        away(0, 3) = 1e5;
        away(2, 3) = 400;
        renderer.render(away, background, imaging, static_cast<uint64_t>(n) + 1000003, empty);
        for (int k = 0; k < 4; ++k)
          timed(empty, timing ? &no_marker : nullptr, timing ? &no_marker_split : nullptr);
        const bool found =
            timed(gray, timing ? &reacquisition : nullptr, timing ? &reacquisition_split : nullptr);
        bool kept = found;
        for (int k = 0; k < 3; ++k)
          kept = timed(gray, timing ? &window : nullptr, timing ? &window_split : nullptr) && kept;
        const Sample s = opencv.run(gray);
        if (!timing) continue;
        ++r.frames;
        r.reacquired += found;
        r.windowed += kept;
        r.opencv_found += s.detected;
        baseline.push_back(s.detect + s.pose);
      }
      r.reacquisition = stage_stats(reacquisition);
      r.window = stage_stats(window);
      r.no_marker = stage_stats(no_marker);
      r.opencv = stage_stats(baseline);
      for (auto [from, to] : {std::pair{&reacquisition_split, &r.reacquisition_split},
                              std::pair{&window_split, &r.window_split},
                              std::pair{&no_marker_split, &r.no_marker_split}}) {
        to->search = stage_stats(from->search);
        to->refine = stage_stats(from->refine);
        to->pose = stage_stats(from->pose);
      }
      rows.push_back(r);
    }
  } catch (...) {
    cv::setNumThreads(threads);
    throw;
  }
  cv::setNumThreads(threads);
  return rows;
}

void print_clutter_table(std::ostream& out, const std::vector<ClutterResult>& rows) {
  out << "cluttered frames: the marker on Debian's opencv-doc photographs at unrelated poses "
         "(340-460 mm, tilt up to 26 deg), one thread; times in ms, p50/p99\n";
  char line[300];
  std::snprintf(line, sizeof line, "%-9s %-7s %-22s %-22s %-16s %-22s\n", "camera", "frames",
                "after a loss (found)", "search window (kept)", "no marker", "opencv-default");
  out << line;
  const auto ms = [](const StageStats& s) {
    return fixed(s.p50_us / 1000, 3) + "/" + fixed(s.p99_us / 1000, 3);
  };
  for (const ClutterResult& r : rows) {
    std::snprintf(
        line, sizeof line, "%-9s %-7d %-22s %-22s %-16s %-22s\n", r.camera.c_str(), r.frames,
        (ms(r.reacquisition) + " (" + std::to_string(r.reacquired) + ")").c_str(),
        (ms(r.window) + " (" + std::to_string(r.windowed) + ")").c_str(), ms(r.no_marker).c_str(),
        (ms(r.opencv) + " (" + std::to_string(r.opencv_found) + ")").c_str());
    out << line;
  }
  out << "where it goes, p50 ms: search (ArUco's candidates and bits) / edge refinement / "
         "pose and its check\n";
  for (const ClutterResult& r : rows) {
    const auto split = [](const ClutterResult::Split& s) {
      return fixed(s.search.p50_us / 1000, 3) + " / " + fixed(s.refine.p50_us / 1000, 3) + " / " +
             fixed(s.pose.p50_us / 1000, 3);
    };
    std::snprintf(line, sizeof line, "%-9s %-7s %-22s %-22s %-22s\n", r.camera.c_str(), "",
                  split(r.reacquisition_split).c_str(), split(r.window_split).c_str(),
                  split(r.no_marker_split).c_str());
    out << line;
  }
  out << "goals (issue 8): after a loss < 2 ms per 1280x720 frame, search window < 0.5 ms, "
         "both p50; no marker no dearer than after a loss (one frame in four also searches "
         "the whole frame at full size, for a marker too small for the reduced image)\n";
}

void print_tracking_table(std::ostream& out, const TrackingBenchmarkOptions& o,
                          const std::vector<PipelineResult>& rows) {
  out << "ostd bench tracking: " << o.frames << " frames per camera over the XY-table sweep, "
      << o.marker_size_mm << " mm " << kDictionary << " id " << kMarkerId
      << " (one frame set for every pipeline), noise " << o.condition.noise_sigma << ", blur "
      << o.condition.defocus_sigma_px << " px, one thread; times in ms, p50/p99\n";
  char line[400];
  std::snprintf(line, sizeof line,
                "%-9s %-15s %-9s %-13s %-13s %-13s %-13s %-13s %-13s %-8s %-8s %-8s\n", "camera",
                "pipeline", "detected", "convert", "detect", "refine", "pose", "filter", "total",
                "lateral", "depth", "rotation");
  out << line;
  std::snprintf(line, sizeof line,
                "%-9s %-15s %-9s %-13s %-13s %-13s %-13s %-13s %-13s %-8s %-8s %-8s\n", "", "", "",
                "p50/p99", "p50/p99", "p50/p99", "p50/p99", "p50/p99", "p50/p99", "mean mm",
                "mean mm", "mean deg");
  out << line;
  const auto ms = [](const StageStats& s) {
    return fixed(s.p50_us / 1000, 3) + "/" + fixed(s.p99_us / 1000, 3);
  };
  for (const PipelineResult& r : rows) {
    const std::string det = std::to_string(r.detected) + "/" + std::to_string(r.frames);
    std::snprintf(line, sizeof line,
                  "%-9s %-15s %-9s %-13s %-13s %-13s %-13s %-13s %-13s %-8s %-8s %-8s\n",
                  r.camera.c_str(), r.pipeline.c_str(), det.c_str(), ms(r.convert).c_str(),
                  ms(r.detect).c_str(), ms(r.refine).c_str(), ms(r.pose).c_str(),
                  ms(r.filter).c_str(), ms(r.total).c_str(), fixed(r.lateral_mm.mean, 3).c_str(),
                  fixed(r.depth_mm.mean, 3).c_str(), fixed(r.rotation_deg.mean, 3).c_str());
    out << line;
  }
  out << "speed-ups (p50 total of the baseline / p50 total of ostd):\n";
  for (const PipelineResult& r : rows) {
    if (r.pipeline.rfind("ostd", 0) != 0) continue;
    for (const PipelineResult& b : rows) {
      if (b.camera != r.camera || b.pipeline.rfind("ostd", 0) == 0) continue;
      out << "  " << r.camera << " " << r.pipeline << " vs " << b.pipeline << ": "
          << fixed(b.total.p50_us / r.total.p50_us, 2) << "x\n";
    }
  }
  out << "goals (issue 4): >= 3x faster than opencv-default at equal or better accuracy; "
         "< 2 ms per 1280x720 frame on one core\n";
}

}  // namespace ostd::bench
