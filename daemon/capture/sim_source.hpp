#pragma once
// sim: — the simulated headset camera. It renders the marker, or the case's rigid marker
// layout, along the paper's section 5.4 experiment (an XY table moving it left and right
// at 400 mm) and hands every frame out with the pose it was rendered with, so the
// tracking chain can be measured against the truth. It never sleeps: the frame loop
// paces it (is_live false).
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "daemon/capture/camera_controls.hpp"
#include "daemon/capture/frame_source.hpp"
#include "daemon/capture/sim_scene.hpp"
#include "daemon/capture/sim_tool.hpp"
#include "daemon/config/case.hpp"
#include "daemon/config/config.hpp"

namespace ostd::capture {

// Table positions of one sweep, in steps (negative = camera −x, left in the image):
// 0, −1 … −steps, −(steps−1) … −1, 0, 1 … steps, steps−1 … 1, 0 — 4·steps + 1 positions.
std::vector<int> xy_table_sweep(int steps);

// The marker→camera transform (mm) with the table at `table_step` — with a layout, the
// case frame→camera transform T_cam_case, the table carrying the whole plate: rotation
// diag(1, −1, −1)·Rx(tilt x)·Ry(tilt y)·Rz(tilt z), i.e. the marker facing the camera and
// then turned about its own x, y, z axes; translation (center x + table_step·step_mm,
// center y, distance_mm).
Eigen::Matrix4d sim_marker_pose(const config::SimConfig& sim, int table_step);

// Path semantics, frame n counted from 0 (F = frames_per_step, S = steps):
//  xy-table: position xy_table_sweep(S)[n / F]. Without camera.loop the source ends after
//            F·(4S + 1) frames; with it the sweep repeats with period 4S positions, so the
//            zero position between sweeps is held F frames like every other.
//  static:   position 0 always; also ends after F·(4S + 1) frames unless camera.loop, so
//            both paths are finite by default as images: and video: are.
//  pivot, drilling: the jaw at position 0, the tool along its script (sim_tool.hpp) over
//            the same F·(4S + 1) frames, and again with camera.loop. The tool is rendered
//            over the jaw (render_over) and its pose is Frame::T_cam_tool_truth. With the
//            other paths the tool is out of view.
//
// Its camera has an exposure time and a gain (controls()): sim.exposure is the scene's
// brightness at kNominalExposureUs and gain 1; a longer exposure scales the light before
// the sensor noise, a gain scales light and noise together, as a sensor's do.
class SimSource final : public FrameSource {
 public:
  // Throws ostd::Error naming the bad [sim] or [tracking] value, or the layout marker
  // the scene cannot render (see SimScene). Empty `layout`: the one marker of
  // [tracking]; otherwise those markers, placed in the case frame.
  SimSource(const config::CameraConfig& cam, const config::SimConfig& sim,
            const config::TrackingConfig& tracking,
            const std::vector<config::LayoutMarker>& layout = {}, const SimTool* tool = nullptr);

  std::optional<Frame> next() override;
  std::string describe() const override;
  CameraControls* controls() override { return &controls_; }

  static constexpr double kNominalExposureUs = 10000;

  // The pose frame n is (or would be) rendered with, T_cam_marker or with a layout
  // T_cam_case (also Frame::T_cam_marker_truth); std::nullopt past a finite path.
  std::optional<Eigen::Matrix4d> pose_at(uint64_t n) const;
  // The tool's pose T_cam_tool in frame n (also Frame::T_cam_tool_truth); std::nullopt
  // without a tool, on the paths that do not move it, or past a finite path.
  std::optional<Eigen::Matrix4d> tool_pose_at(uint64_t n) const;
  const SimScene& scene() const { return scene_; }

 private:
  config::SimConfig sim_;
  std::string dictionary_;
  int marker_id_ = 0;
  double marker_size_mm_ = 0;
  std::vector<int> layout_ids_;  // the layout's ids, in its order; empty without one
  bool loop_ = false;
  std::vector<int> positions_;  // table step per path position
  uint64_t frames_ = 0;         // frames produced so far
  SimScene scene_;
  std::optional<SimTool> tool_;
  std::optional<SimScene> tool_scene_;  // the tool's card, rendered over the jaw
  // Exposure 100 µs to 100 ms, gain 1 to 16.
  class Controls final : public CameraControls {
   public:
    std::optional<ControlRange> exposure_us() const override;
    std::optional<ControlRange> gain() const override;
    void set_exposure_us(double us) override;
    void set_gain(double value) override;
    std::string describe() const override;

    double exposure_us_ = kNominalExposureUs;
    double gain_ = 1.0;
  } controls_;
  // Reused between frames: the frame's own Mat is new each time because its consumer
  // may keep it.
  cv::Mat radiance_, blurred_, noise_;
};

}  // namespace ostd::capture
