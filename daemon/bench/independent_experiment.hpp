#pragma once
// The tracker on frames it never saw the like of: markers texture-mapped onto real
// photographs by warped_marker_frames (no code shared with the simulator), either each
// frame at a new, unrelated pose, or as a head's motion broken by jumps, dropped frames
// and a covered marker. Every frame's outcome is kept, so that tests bound each frame
// rather than a mean, beside OpenCV's own pipeline on the same frames (its sub-pixel
// corners and the best-fitting IPPE pose, i.e. no memory of earlier frames).
#include <iosfwd>
#include <string>
#include <vector>

#include "daemon/bench/warped_marker_frames.hpp"
#include "daemon/config/config.hpp"
#include "daemon/tracking/marker_tracker.hpp"

namespace ostd::bench {

struct IndependentSetup {
  std::string name;
  WarpedCamera camera;
  PrintedMarker marker;
  WarpedImaging imaging;
  PoseRange range;
  bool sequence = false;  // false: every frame an unrelated pose; true: event_sequence()
  SequenceOptions sequence_options;
  int frames = 150;
  uint64_t seed = 7;
};

// The paper's camera (Table 1) at width × height (scaled and cropped as sim_frames does).
WarpedCamera paper_camera(int width, int height);
// The conditions: a 50 mm DICT_4X4_50 marker on the photographs at 340–460 mm,
// ±26° tilt, any roll, blur 0.6 px, noise σ 2, the paper's camera; "unrelated" frames and
// "jumps" sequences at 640×480, and unrelated frames at 1280×720.
std::vector<IndependentSetup> standard_independent_setups(int frames);

struct FrameOutcome {
  SequenceEvent event = SequenceEvent::kStart;
  bool visible = true;
  int64_t since_previous_visible_us = 0;
  // ostd, tracking the frames in order as the daemon does.
  bool detected = false, verified = false, ambiguous = false, continued = false;
  double lateral_mm = 0, depth_mm = 0, rotation_deg = 0, normal_deg = 0;
  // OpenCV's pipeline on the same frame.
  bool baseline_detected = false;
  double baseline_lateral_mm = 0, baseline_depth_mm = 0, baseline_rotation_deg = 0,
         baseline_normal_deg = 0;

  // Drawn as if right: the daemon shows it at full intensity.
  bool confident() const { return detected && verified && !ambiguous; }
};

struct IndependentResult {
  std::string name;
  std::vector<FrameOutcome> frames;
};

// Runs the setup through a tracker made with `tracking` and `tracker` (its camera is the
// setup's, exactly: this measures tracking, not calibration).
IndependentResult run_independent(const IndependentSetup& setup,
                                  const config::TrackingConfig& tracking,
                                  const tracking::TrackerOptions& tracker);

// Gross: off by more than 2 mm or 2°. Wrong tilt: the marker's normal more than 5° off
// (the planar ambiguity's other pose).
constexpr double kGrossMm = 2.0;
constexpr double kGrossDeg = 2.0;
constexpr double kWrongTiltDeg = 5.0;

void print_independent_table(std::ostream& out, const std::vector<IndependentResult>& results);

}  // namespace ostd::bench
