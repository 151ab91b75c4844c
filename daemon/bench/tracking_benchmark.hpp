#pragma once
// `ostd bench tracking`: per-stage timings of the tracker against the two pipelines a user
// would otherwise pick, on the same simulated frames in the same run, and the accuracy of
// each on those frames. Figures only; nothing here passes or fails.
#include <iosfwd>
#include <string>
#include <vector>

#include "daemon/bench/accuracy_experiment.hpp"
#include "daemon/bench/sim_frames.hpp"
#include "daemon/config/config.hpp"
#include "daemon/tracking/marker_tracker.hpp"
#include "daemon/tracking/pose_filter.hpp"

namespace ostd::bench {

struct TrackingBenchmarkOptions {
  config::SimConfig sim;  // the 640×480 set-up; the table sweep is spread over `frames`
  double marker_size_mm = 50.0;
  std::vector<CameraSetup> cameras;
  ImageCondition condition;            // the sim's default webcam: noise σ 2, blur 0.6 px
  int frames = 255;                    // per camera
  tracking::TrackerOptions tracker;    // the daemon's ([tracking] roi_search, detect_scale)
  tracking::PoseFilterOptions filter;  // the daemon's [filter]
  double fps = 30.0;                   // the frames' capture rate, for the filter
  double prediction_ms = 30.0;         // how far ahead the filter predicts
};
TrackingBenchmarkOptions default_tracking_benchmark(const config::Config& config, int frames);

struct StageStats {
  double p50_us = 0, p99_us = 0;
};

struct PipelineResult {
  std::string camera;
  std::string pipeline;
  int frames = 0, detected = 0;
  StageStats convert, detect, refine, pose, filter, total;
  Stats lateral_mm, depth_mm, rotation_deg;
};

// Every pipeline on every frame, one thread (OpenCV's pool is set to 1 for the run).
std::vector<PipelineResult> run_tracking_benchmark(const TrackingBenchmarkOptions& options);
void print_tracking_table(std::ostream& out, const TrackingBenchmarkOptions& options,
                          const std::vector<PipelineResult>& rows);

// The slow paths, on cluttered frames: the marker texture-mapped onto Debian's photographs
// (warped_marker_frames) at unrelated poses. Per frame, on one thread: the frame after a
// loss (reacquisition), the same frame again 1/fps later (the search window), frames with
// no marker at all (the photograph alone, several in a row), and OpenCV's default ArUco +
// solvePnP on the frame with the marker.
struct ClutterResult {
  std::string camera;
  int frames = 0, reacquired = 0, windowed = 0, opencv_found = 0;
  StageStats reacquisition, window, no_marker, opencv;
  // Where the time of each path goes (p50): ArUco's search, the edge refinement, and the
  // pose with its check.
  struct Split {
    StageStats search, refine, pose;
  };
  Split reacquisition_split, window_split, no_marker_split;
};
std::vector<ClutterResult> run_clutter_benchmark(const TrackingBenchmarkOptions& options,
                                                 int frames);
void print_clutter_table(std::ostream& out, const std::vector<ClutterResult>& rows);

}  // namespace ostd::bench
