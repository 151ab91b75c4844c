#include "daemon/capture/sim_source.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"

namespace ostd::capture {

namespace {

// Noise of frame n depends only on (seed, n), so any frame can be reproduced alone and
// two runs with one seed are identical whatever else they do.
uint64_t frame_noise_state(unsigned seed, uint64_t n) {
  uint64_t z = (static_cast<uint64_t>(seed) << 32) ^ (n + 0x9e3779b97f4a7c15ULL);
  // splitmix64 finaliser: neighbouring (seed, n) pairs give unrelated generator states.
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  z ^= z >> 31;
  return z == 0 ? 1 : z;  // cv::RNG treats a zero state specially
}

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

}  // namespace

std::vector<int> xy_table_sweep(int steps) {
  std::vector<int> p{0};
  for (int i = 1; i <= steps; ++i) p.push_back(-i);
  for (int i = steps - 1; i >= 0; --i) p.push_back(-i);
  for (int i = 1; i <= steps; ++i) p.push_back(i);
  for (int i = steps - 1; i >= 0; --i) p.push_back(i);
  return p;
}

Eigen::Matrix4d sim_marker_pose(const config::SimConfig& sim, int table_step) {
  constexpr double deg = std::numbers::pi / 180.0;
  const Eigen::Matrix3d facing = Eigen::Vector3d(1, -1, -1).asDiagonal();
  const Eigen::Matrix3d tilt = (Eigen::AngleAxisd(sim.tilt_deg[0] * deg, Eigen::Vector3d::UnitX()) *
                                Eigen::AngleAxisd(sim.tilt_deg[1] * deg, Eigen::Vector3d::UnitY()) *
                                Eigen::AngleAxisd(sim.tilt_deg[2] * deg, Eigen::Vector3d::UnitZ()))
                                   .toRotationMatrix();
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.block<3, 3>(0, 0) = facing * tilt;
  T.block<3, 1>(0, 3) = Eigen::Vector3d(sim.center_mm[0] + table_step * sim.step_mm,
                                        sim.center_mm[1], sim.distance_mm);
  return T;
}

namespace {

// Checks the [sim] values the scene does not check itself, before anything is built.
const config::SimConfig& checked(const config::SimConfig& sim) {
  if (sim.path != "xy-table" && sim.path != "static" && sim.path != "pivot" &&
      sim.path != "drilling") {
    throw Error("sim: unknown path \"" + sim.path +
                "\"; expected xy-table, static, pivot or drilling");
  }
  if (!(sim.distance_mm > 0)) throw Error("sim: distance_mm must be positive");
  if (sim.steps < 0) throw Error("sim: steps must be 0 or more");
  if (sim.frames_per_step < 1) throw Error("sim: frames_per_step must be 1 or more");
  if (!(sim.noise_sigma >= 0)) throw Error("sim: noise_sigma must be 0 or more");
  if (!(sim.blur_sigma_px >= 0)) throw Error("sim: blur_sigma_px must be 0 or more");
  if (!(sim.exposure >= 0)) throw Error("sim: exposure must be 0 or more");
  return sim;
}

}  // namespace

SimSource::SimSource(const config::CameraConfig& cam, const config::SimConfig& sim,
                     const config::TrackingConfig& tracking,
                     const std::vector<config::LayoutMarker>& layout, const SimTool* tool)
    : sim_(checked(sim)),
      dictionary_(tracking.dictionary),
      marker_id_(tracking.marker_ids.empty() ? 0 : tracking.marker_ids.front()),
      marker_size_mm_(tracking.marker_size_mm),
      loop_(cam.loop),
      positions_(sim.path == "xy-table" ? xy_table_sweep(sim.steps)
                                        : std::vector<int>(4 * sim.steps + 1, 0)),
      scene_(cam.width, cam.height, sim, tracking, layout) {
  for (const config::LayoutMarker& m : layout) layout_ids_.push_back(m.id);
  const bool tool_path = sim.path == "pivot" || sim.path == "drilling";
  if (tool_path && tool == nullptr) {
    throw Error("sim: path \"" + sim.path + "\" moves the tool; name a tool file in [tool] file");
  }
  if (tool != nullptr) {
    tool_ = *tool;
    try {
      tool_scene_.emplace(cam.width, cam.height, sim, tracking, tool->markers,
                          SimScene::Backing::kCard);
    } catch (const Error& e) {
      throw Error(std::string("the tool: ") + e.what());
    }
    if (sim.path == "drilling") {
      if (!tool->plan) throw Error("sim: path \"drilling\" needs the case's [plan]");
      (void)drilling_script(sim, *tool->plan);  // throws for a plan it cannot drill
    }
  }
  radiance_.create(cam.height, cam.width, CV_32FC1);
  blurred_.create(cam.height, cam.width, CV_32FC1);
  noise_.create(cam.height, cam.width, CV_32FC1);
}

std::optional<Eigen::Matrix4d> SimSource::pose_at(uint64_t n) const {
  const uint64_t fps = static_cast<uint64_t>(sim_.frames_per_step);
  uint64_t pos = n / fps;
  if (!loop_) {
    if (pos >= positions_.size()) return std::nullopt;
  } else {
    // The sweep's last position repeats its first, so a looping path skips it.
    const uint64_t period = positions_.size() > 1 ? positions_.size() - 1 : 1;
    pos %= period;
  }
  return sim_marker_pose(sim_, positions_[pos]);
}

std::optional<Eigen::Matrix4d> SimSource::tool_pose_at(uint64_t n) const {
  if (!tool_ || (sim_.path != "pivot" && sim_.path != "drilling")) return std::nullopt;
  const std::optional<Eigen::Matrix4d> T_cam_case = pose_at(n);
  if (!T_cam_case) return std::nullopt;
  const uint64_t frames = static_cast<uint64_t>(sim_.frames_per_step) * positions_.size();
  return *T_cam_case * sim_tool_pose(sim_, *tool_, n, frames);
}

std::optional<Frame> SimSource::next() {
  const std::optional<Eigen::Matrix4d> pose = pose_at(frames_);
  if (!pose) return std::nullopt;
  const std::optional<Eigen::Matrix4d> tool_pose = tool_pose_at(frames_);

  scene_.render(*pose, radiance_);
  if (tool_pose) tool_scene_->render_over(*tool_pose, radiance_);
  // The light the exposure lets in, before the sensor's noise; the gain after it.
  const double light = controls_.exposure_us_ / kNominalExposureUs;
  if (light != 1.0) radiance_.convertTo(radiance_, -1, light);
  const cv::Mat* img = &radiance_;
  if (sim_.blur_sigma_px > 0) {
    cv::GaussianBlur(radiance_, blurred_, cv::Size(), sim_.blur_sigma_px, sim_.blur_sigma_px,
                     cv::BORDER_REPLICATE);
    img = &blurred_;
  }
  if (sim_.noise_sigma > 0) {
    cv::RNG rng(frame_noise_state(sim_.seed, frames_));
    rng.fill(noise_, cv::RNG::NORMAL, 0.0, sim_.noise_sigma);
    cv::add(*img, noise_, blurred_);
    img = &blurred_;
  }
  Frame f;
  img->convertTo(f.gray, CV_8U, controls_.gain_);  // rounds to nearest, clamps to 0..255
  f.t_capture_us = monotonic_us();
  f.sequence = frames_++;
  f.T_cam_marker_truth = *pose;
  f.T_cam_tool_truth = tool_pose;
  return f;
}

std::string SimSource::describe() const {
  std::string d = "sim: " + sim_.path + " " + std::to_string(scene_.width()) + "x" +
                  std::to_string(scene_.height()) + " " + dictionary_;
  if (layout_ids_.empty()) {
    d += " id " + std::to_string(marker_id_) + ", " + fmt(marker_size_mm_) + " mm marker";
  } else {
    d += ", layout of " + std::to_string(layout_ids_.size()) + " marker" +
         (layout_ids_.size() == 1 ? "" : "s") + " (ids";
    for (int id : layout_ids_) d += " " + std::to_string(id);
    d += ")";
  }
  d += " at " + fmt(sim_.distance_mm) + " mm";
  if (tool_) d += ", tool of " + std::to_string(tool_->markers.size()) + " marker(s)";
  if (sim_.path == "xy-table") {
    d += ", " + std::to_string(sim_.steps) + " x " + fmt(sim_.step_mm) + " mm steps each side";
  }
  d += ", " + std::to_string(sim_.frames_per_step) + " frames per position" +
       (loop_ ? ", looping" : "") + ", noise " + fmt(sim_.noise_sigma) + ", blur " +
       fmt(sim_.blur_sigma_px) + " px";
  return d;
}

std::optional<ControlRange> SimSource::Controls::exposure_us() const {
  return ControlRange{100, 100000, 1, exposure_us_};
}

std::optional<ControlRange> SimSource::Controls::gain() const {
  return ControlRange{1, 16, 0.01, gain_};
}

void SimSource::Controls::set_exposure_us(double us) {
  exposure_us_ = std::clamp(us, 100.0, 100000.0);
}

void SimSource::Controls::set_gain(double value) {
  gain_ = std::clamp(value, 1.0, 16.0);
}

std::string SimSource::Controls::describe() const {
  return "exposure 100..100000 us, gain 1..16 (simulated)";
}

}  // namespace ostd::capture
