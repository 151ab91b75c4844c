#pragma once
// The exposure loop of ostd's own. A camera's automatic exposure measures the whole
// frame, and on a bright jaw model or a dark room it lets the marker's white clip, which
// moves its edges inwards and puts one marker's depth millimetres off (README,
// "Tracking"). This loop measures the marker itself — the white just outside its black
// border and the border — on the corners the tracker refined, and sets the camera's
// exposure and gain so that the white stays below saturation and the black above the
// noise floor.
#include <array>
#include <cstdint>
#include <optional>
#include <ostream>
#include <string>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "daemon/capture/camera_controls.hpp"
#include "daemon/capture/frame_source.hpp"
#include "daemon/config/config.hpp"
#include "daemon/tracking/marker_tracker.hpp"

namespace ostd::exposure {

// Grey levels (0..255) measured on one marker in one frame.
struct MarkerLevels {
  double white = 0;    // 95th percentile of the white quiet zone just outside the border
  double black = 0;    // 10th percentile of the black border
  double clipped = 0;  // share of the white samples at 255
  int samples = 0;     // of each
};

// Samples `gray` (CV_8UC1) half a cell outside the marker (its white quiet zone, which a
// printed marker must have, at least one cell wide) and along the middle of its black
// border, the marker being `cells` cells across (its bits plus the border) with outer
// corners `corners` in ArUco order. std::nullopt when fewer than half of the samples lie
// in the image.
std::optional<MarkerLevels> measure_marker(const cv::Mat& gray,
                                           const std::array<cv::Point2f, 4>& corners, int cells);

// Cells across a marker of an OpenCV dictionary ("DICT_4X4_50": 6). Throws ostd::Error for
// an unknown name.
int marker_cells(const std::string& dictionary);

class ExposureLoop {
 public:
  // `marker_cells` as marker_cells(tracking.dictionary). Changes go to `log` (the journal).
  ExposureLoop(const config::ExposureConfig& config, int marker_cells, std::ostream& log);

  // A camera was (re)opened: "manual" sets exposure_us and gain, "marker" sets where it
  // stands (the configured start the first time, then what it had reached), "camera"
  // touches nothing. A camera without the controls is logged once and left alone.
  void on_open(capture::FrameSource& source);

  // One frame and what the tracker found in it: measures the marker and, in "marker"
  // mode, corrects the exposure. Without a marker the settings are held.
  void update(const capture::Frame& frame, const tracking::TrackResult& tracked,
              capture::FrameSource& source);

  const std::optional<MarkerLevels>& last_levels() const { return levels_; }
  double exposure_us() const { return exposure_us_; }  // 0 until known
  double gain() const { return gain_; }
  uint64_t changes() const { return changes_; }  // corrections applied so far

 private:
  void apply(capture::CameraControls& controls, double factor);

  config::ExposureConfig config_;
  int cells_;
  std::ostream& log_;
  std::optional<MarkerLevels> levels_;
  double exposure_us_ = 0;
  double gain_ = 0;
  double base_gain_ = 0;  // the gain the loop does not go below while it can expose longer
  // After a change, frames are skipped until the camera can have applied it: at least
  // kSettleFrames of them, and only frames captured a few frame intervals after it.
  int settle_frames_ = 0;
  int64_t changed_us_ = 0;
  int64_t last_capture_us_ = 0;
  double frame_interval_us_ = 33333;  // running estimate from the capture timestamps
  bool warned_no_controls_ = false;
  int64_t last_log_us_ = 0;
  uint64_t changes_ = 0;
};

}  // namespace ostd::exposure
