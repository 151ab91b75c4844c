#pragma once
// When is the previous frame evidence for this one? Only when the motion between them is
// one a head can make in the time between them. The tracker carries three things over
// from frame to frame — the search window, the evidence on the planar ambiguity's two
// branches, and the pose the filter smooths — and each is wrong when the frames show
// different poses: after a fast turn, a hand that covered the marker, dropped frames, or
// an image folder of unrelated photographs. So a frame continues the previous one only
// when the time between them is short, the marker's place and size in the image moved no
// more than the fastest head can move them, and a pose of this frame is within the same
// bounds of the previous pose. Everything is judged from timestamps passed in, never from
// a clock, so a replay judges alike.
#include <cstdint>

#include <Eigen/Core>

namespace ostd::tracking {

struct MotionLimits {
  // The fastest the jaw model moves relative to the camera on a trainee's head: a quick
  // head turn (about 200°/s is a fast one; drilling is far slower) and the head's own
  // speed. A turn moves the whole image and swings the marker around the camera, so it
  // bounds the marker's image motion too.
  double max_rotation_deg_s = 200.0;
  double max_speed_mm_s = 500.0;
  // Frames further apart than this are unrelated, whatever they show.
  double max_gap_ms = 150.0;
  // What one frame's pose can be off by on its own, so that noise is not taken for a
  // jump: a fraction of the distance plus a constant, and an angle (the tilt of a small,
  // far marker is weakly observed).
  double position_noise_fraction = 0.02;
  double position_noise_mm = 2.0;
  double rotation_noise_deg = 5.0;
  // The same for the marker's image: its centre to a fraction of its side plus pixels,
  // its size (a tilt foreshortens it too) to a fraction.
  double image_noise_fraction = 0.25;
  double image_noise_px = 4.0;
  double size_noise_fraction = 0.15;
};

// Where a frame shows the case: the centre and the mean side of the marker that carried
// the pose (pixels), and which marker of the layout that was. Footprints of different
// markers are not compared; the pose still is.
struct ImageFootprint {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double side_px = 0;
  int marker = -1;
};

class MotionModel {
 public:
  MotionModel(const MotionLimits& limits, double focal_px);

  // Forget the previous frame.
  void reset();
  bool has_previous() const { return has_previous_; }
  const Eigen::Matrix4d& previous_pose() const { return pose_; }

  // Could the case have moved from the previous accepted frame to `now` (monotonic µs)
  // with the footprint `footprint`? False without a previous frame.
  bool image_continues(const ImageFootprint& footprint, int64_t now_us) const;
  // Could it have moved to the pose T_cam_case (mm)? False without a previous frame.
  bool pose_continues(const Eigen::Matrix4d& T_cam_case, int64_t now_us) const;
  // The frame at now_us showed the case at T_cam_case with `footprint`.
  void accept(const Eigen::Matrix4d& T_cam_case, const ImageFootprint& footprint, int64_t now_us);

 private:
  // Seconds since the previous frame, or a negative value when it is no evidence at all
  // (none, not before now, or too long ago).
  double elapsed_s(int64_t now_us) const;

  MotionLimits limits_;
  double focal_px_ = 0;
  bool has_previous_ = false;
  Eigen::Matrix4d pose_ = Eigen::Matrix4d::Identity();
  ImageFootprint footprint_;
  int64_t t_us_ = 0;
};

}  // namespace ostd::tracking
