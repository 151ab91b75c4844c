#pragma once
// Test frames made without the simulator: a printed ArUco marker on a white card, texture-
// mapped onto a real photograph by casting a ray through every sub-pixel of the camera
// and intersecting it with the card's plane, then box-filtered down, blurred and noised.
// It shares no code with capture::SimScene (which renders an exact piecewise-constant
// plane with selective supersampling), nor with the tracker's geometry: the lens is
// inverted by its own Newton iteration and the texture is sampled by cv::remap. Poses are
// drawn at random and independently, each frame a new pose, so that a tracker that carries
// its past into an unrelated frame shows it. The backgrounds are the photographs Debian's
// opencv-doc ships (buildings, fruit, a sudoku, a chessboard: real clutter with edges and
// quads), which a synthetic plate does not have.
#include <cstdint>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "daemon/model/camera.hpp"

namespace ostd::bench {

struct WarpedCamera {
  int width = 640, height = 480;
  model::Intrinsics intrinsics;
  model::Distortion distortion;
};

// The marker as printed: `id` of `dictionary`, a black square of side `side_mm`, on a white
// card reaching `quiet_cells` cells beyond the black border on every side.
struct PrintedMarker {
  std::string dictionary = "DICT_4X4_50";
  int id = 0;
  double side_mm = 50.0;
  double quiet_cells = 1.5;
};

// What the camera adds. White is `white` grey levels, black `black`, before the gain.
struct WarpedImaging {
  double blur_sigma_px = 0.6;
  double noise_sigma = 2.0;
  double white = 225.0;
  double black = 30.0;
  double gain = 1.0;
  int supersampling = 4;  // sub-pixels per pixel along each axis
};

// The folder of Debian's opencv-doc example images.
std::filesystem::path opencv_sample_images();
// Grey photographs of at least width × height, loaded from `folder` (those of the given
// names that exist there, each scaled and cropped to exactly width × height). Throws
// ostd::Error when none is there.
std::vector<cv::Mat> load_backgrounds(const std::filesystem::path& folder, int width, int height,
                                      const std::vector<std::string>& names);
// The photographs used by default: several kinds of clutter.
const std::vector<std::string>& default_background_names();

class WarpedMarkerRenderer {
 public:
  WarpedMarkerRenderer(const WarpedCamera& camera, const PrintedMarker& marker);

  // Renders the card at T_cam_marker (marker frame: x right, y up along the printed
  // marker, z out of the paper; mm) over `background` (CV_8UC1, the camera's size) into
  // `out` (CV_8UC1). `seed` draws the noise.
  void render(const Eigen::Matrix4d& T_cam_marker, const cv::Mat& background,
              const WarpedImaging& imaging, uint64_t seed, cv::Mat& out);

  const WarpedCamera& camera() const { return camera_; }
  const PrintedMarker& marker() const { return marker_; }
  // Half the side of the white card, mm.
  double card_half_mm() const { return card_half_mm_; }
  // Pixel of a marker-frame point through the camera, lens included.
  Eigen::Vector2d project(const Eigen::Matrix4d& T_cam_marker, const Eigen::Vector3d& p) const;

 private:
  WarpedCamera camera_;
  PrintedMarker marker_;
  cv::Mat texture_;           // the card, 0 (black) .. 1 (white), and 1: CV_32FC2
  double texels_per_mm_ = 0;  // texture resolution
  double card_half_mm_ = 0;   // half the card's side
  cv::Mat rays_;              // CV_64FC2: the undistorted normalised ray of every sub-pixel
  int rays_supersampling_ = 0;
  cv::Mat map_x_, map_y_, sampled_, background_, hi_;  // reused between frames
};

// Random poses of the marker, each independent of the last: tilt from the camera's axis
// uniform in [0, max_tilt_deg] about a random axis in the marker's plane, any roll,
// distance uniform in [min_mm, max_mm], and a position such that the whole card is in
// view with `margin_px` to spare.
struct PoseRange {
  double max_tilt_deg = 26.0;
  double min_distance_mm = 340.0;
  double max_distance_mm = 460.0;
  double margin_px = 8.0;
};
Eigen::Matrix4d random_marker_pose(std::mt19937_64& rng, const WarpedMarkerRenderer& renderer,
                                   const PoseRange& range);

// A head that mostly moves smoothly, and the events that break that: a jump to another
// pose (a fast turn, or another jaw model), frames the camera dropped, and the marker
// hidden (a hand) and uncovered again where it was or somewhere else.
enum class SequenceEvent {
  kStart,              // the first frame
  kSmooth,             // 1/fps after the previous frame, moved smoothly
  kJump,               // 1/fps after the previous frame, at an unrelated pose
  kAfterDrop,          // several frame periods after the previous frame, moved smoothly
  kHidden,             // the marker is covered: the background alone
  kUncoveredSame,      // after kHidden frames, where the smooth motion took it
  kUncoveredElsewhere  // after kHidden frames, at an unrelated pose
};
const char* to_string(SequenceEvent event);

struct SequenceFrame {
  SequenceEvent event = SequenceEvent::kStart;
  int64_t t_us = 0;                                            // capture time
  Eigen::Matrix4d T_cam_marker = Eigen::Matrix4d::Identity();  // when not kHidden
  int64_t since_previous_visible_us = 0;  // time since the marker was last in view
};

struct SequenceOptions {
  int frames = 300;
  double fps = 30.0;
  // The smooth motion: a head looking at the jaw, drilling or turning slowly.
  double speed_mm_s = 60.0;
  double turn_deg_s = 20.0;
  // Per frame, the chance that each event starts.
  double jump = 0.04, drop = 0.04, hide = 0.04;
  int max_dropped = 8;  // frame periods lost in a drop: 2 to this
  int max_hidden = 8;   // frames hidden: 1 to this
};
std::vector<SequenceFrame> event_sequence(std::mt19937_64& rng,
                                          const WarpedMarkerRenderer& renderer,
                                          const PoseRange& range, const SequenceOptions& options);

}  // namespace ostd::bench
