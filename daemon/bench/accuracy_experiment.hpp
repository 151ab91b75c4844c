#pragma once
// The paper's section 5.4 error experiment on the simulated camera: a 50 mm marker at
// 400 mm moved left and right by an XY table, seen by the paper's 640×480 camera
// (Table 1) and by a 1280×720 camera, under the image conditions a webcam really has.
// Per condition it measures the pose against the rendered truth: translation (lateral
// and depth), rotation, the corners (image and, for the Fig. 8 plot, marker corners A–D
// in camera x and y), jitter with the marker still, and the overlay's registration error
// at the implant site through the calibrated display projection.
#include <array>
#include <filesystem>
#include <iosfwd>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "daemon/bench/sim_frames.hpp"
#include "daemon/config/case.hpp"
#include "daemon/config/config.hpp"
#include "daemon/model/calibration.hpp"
#include "daemon/tracking/marker_tracker.hpp"
#include "daemon/tracking/pose_filter.hpp"

namespace ostd::bench {

struct ExperimentOptions {
  config::SimConfig sim;  // the 640×480 set-up: distance, table path, intrinsics, seed
  config::TrackingConfig tracking;
  // Empty: the one marker of `tracking`. Else a case's marker layout, tracked as the
  // daemon tracks it; corners A–D are then those of the layout marker at the case
  // frame's origin (the case marker) or, without one there, of the first marker.
  std::vector<config::LayoutMarker> layout;
  model::Calibration calibration;  // the display projection for the registration error
  tracking::TrackerOptions tracker;
  tracking::PoseFilterOptions filter;  // for the filtered jitter, frames at camera.fps
  double fps = 30.0;
  std::vector<ImageCondition> conditions;
  std::vector<CameraSetup> cameras;
  int frames_per_step = 15;  // frames at each table position (fresh noise each)
  int jitter_frames = 100;   // frames with the marker still at the table's zero
  // The implant site in marker coordinates (mm): 30 mm from the marker's centre, below
  // it in the marker plane, where the jaw model's bone lies.
  Eigen::Vector3d implant_site_mm{0.0, -30.0, 0.0};
};
// The paper's set-up from a loaded configuration: the 640×480 and 1280×720 cameras and
// standard_conditions(); `quick` holds 2 frames per position and 12 still frames.
// clean, noise, motion-blur, defocus, dim, bright, uneven-light.
std::vector<ImageCondition> standard_conditions();

ExperimentOptions default_experiment(const config::Config& config,
                                     const model::Calibration& calibration, bool quick,
                                     const std::vector<config::LayoutMarker>& layout = {});

struct Stats {
  double mean = 0, p95 = 0, max = 0;
};
Stats stats_of(std::vector<double> values);

struct ConditionResult {
  std::string camera;
  std::string condition;
  int frames = 0;
  int detected = 0;
  Stats lateral_mm, depth_mm, rotation_deg;
  Stats corner_px;                // refined corner to its true image, pixels
  double corner_bias_px = 0;      // mean of that offset along the outward diagonal
  double jitter_mm = 0;           // std-dev of the position, marker still (3-D, RMS of x y z)
  double jitter_filtered_mm = 0;  // the same after the pose filter, once it has settled
  int jitter_detected = 0;
  Stats registration_px, registration_mm;  // implant site on the display / at the jaw
  // Fig. 8: per table position (mm), the mean error of corners A–D (the marker's
  // top-left, top-right, bottom-right, bottom-left) in camera x and in camera y, mm.
  std::vector<double> table_mm;
  std::vector<std::array<double, 4>> corner_x_mm, corner_y_mm;
};

// One row per camera × condition, in that order.
std::vector<ConditionResult> run_accuracy_experiment(const ExperimentOptions& options);

// The table, with the goals for the 640×480 camera.
void print_accuracy_table(std::ostream& out, const ExperimentOptions& options,
                          const std::vector<ConditionResult>& rows);

// Fig. 8 in the paper's manner for `condition`: per camera, the error of corners A–D in x
// and in y against the table position. Throws ostd::Error when the file can't be written.
void write_fig8_plot(const std::filesystem::path& png, const std::vector<ConditionResult>& rows,
                     const std::string& condition);

struct RefinementResult {
  std::string method;  // e.g. "subpix(w=5,acc=0.1)"
  tracking::TrackerOptions tracker;
  std::vector<ConditionResult> rows;
};
// The experiment with each of OpenCV's refinements (and the tuned subpix window, and
// edge lines) on `conditions` of the first camera.
std::vector<RefinementResult> compare_refinements(const ExperimentOptions& options,
                                                  const std::vector<std::string>& conditions);
void print_refinement_table(std::ostream& out, const std::vector<RefinementResult>& results);

}  // namespace ostd::bench
