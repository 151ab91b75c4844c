#include "daemon/bench/sim_frames.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/capture/sim_source.hpp"

namespace ostd::bench {
namespace {

config::SimConfig at_unit_exposure(config::SimConfig sim) {
  sim.exposure = 1.0;
  return sim;
}

// A horizontal box of `length` px as a 1×K kernel whose taps are the box's overlap with
// each pixel, so a fractional length blurs by exactly that travel, centred.
cv::Mat box_kernel(double length) {
  const int half = static_cast<int>(std::ceil(0.5 * length));
  cv::Mat k(1, 2 * half + 1, CV_32F);
  double sum = 0;
  for (int i = -half; i <= half; ++i) {
    const double overlap =
        std::max(0.0, std::min(i + 0.5, 0.5 * length) - std::max(i - 0.5, -0.5 * length));
    k.at<float>(0, i + half) = static_cast<float>(overlap);
    sum += overlap;
  }
  return k / sum;
}

}  // namespace

model::Intrinsics intrinsics_of(const config::SimConfig& sim) {
  model::Intrinsics k;
  k.fx = sim.intrinsics[0];
  k.skew = sim.intrinsics[1];
  k.cx = sim.intrinsics[2];
  k.fy = sim.intrinsics[3];
  k.cy = sim.intrinsics[4];
  return k;
}

model::Distortion distortion_of(const config::SimConfig& sim) {
  return {sim.distortion[0], sim.distortion[1], sim.distortion[2], sim.distortion[3],
          sim.distortion[4]};
}

CameraSetup scaled_camera(const config::SimConfig& sim, int width, int height) {
  CameraSetup c;
  c.name = std::to_string(width) + "x" + std::to_string(height);
  c.width = width;
  c.height = height;
  c.sim = sim;
  const double s = width / 640.0;
  const double crop = 0.5 * (480.0 * s - height);  // rows cut off the top
  c.sim.intrinsics = {sim.intrinsics[0] * s, sim.intrinsics[1] * s, sim.intrinsics[2] * s,
                      sim.intrinsics[3] * s, sim.intrinsics[4] * s - crop};
  // Pixel centres are integers: scaling by s moves centre x to s·x + (s − 1)/2.
  c.sim.intrinsics[2] += 0.5 * (s - 1);
  c.sim.intrinsics[4] += 0.5 * (s - 1);
  return c;
}

ConditionedSim::ConditionedSim(const CameraSetup& camera, const config::TrackingConfig& tracking,
                               const std::vector<config::LayoutMarker>& layout)
    : setup_(camera),
      scene_(camera.width, camera.height, at_unit_exposure(camera.sim), tracking, layout),
      pixel_scale_(camera.sim.intrinsics[0] / 520.7812) {
  ramp_.create(camera.height, camera.width, CV_32F);
}

Eigen::Matrix4d ConditionedSim::pose(int table_step) const {
  return capture::sim_marker_pose(setup_.sim, table_step);
}

void ConditionedSim::frame(int table_step, const ImageCondition& c, uint64_t seed, cv::Mat& gray) {
  auto it = radiance_.find(table_step);
  if (it == radiance_.end()) {
    cv::Mat r;
    scene_.render(pose(table_step), r);
    it = radiance_.emplace(table_step, r).first;
  }
  it->second.convertTo(work_, CV_32F, c.exposure);
  if (c.gradient != 0.0) {
    for (int u = 0; u < setup_.width; ++u) {
      const float f =
          static_cast<float>(1.0 + c.gradient * (1.0 - 2.0 * u / std::max(1, setup_.width - 1)));
      ramp_.col(u).setTo(f);
    }
    cv::multiply(work_, ramp_, work_);
  }
  if (c.defocus_sigma_px > 0) {
    const double sigma = c.defocus_sigma_px * pixel_scale_;
    cv::GaussianBlur(work_, blurred_, cv::Size(), sigma, sigma, cv::BORDER_REPLICATE);
    std::swap(work_, blurred_);
  }
  if (c.motion_blur_px > 0) {
    cv::filter2D(work_, blurred_, -1, box_kernel(c.motion_blur_px * pixel_scale_),
                 cv::Point(-1, -1), 0, cv::BORDER_REPLICATE);
    std::swap(work_, blurred_);
  }
  if (c.noise_sigma > 0) {
    // splitmix64 of the seed: neighbouring seeds give unrelated noise.
    uint64_t z = seed + 0x9e3779b97f4a7c15ULL;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
    cv::RNG rng(z == 0 ? 1 : z);
    noise_.create(work_.size(), CV_32F);
    rng.fill(noise_, cv::RNG::NORMAL, 0.0, c.noise_sigma);
    work_ += noise_;
  }
  work_.convertTo(gray, CV_8U);  // rounds and clips to 0..255, as a sensor's ADC
}

}  // namespace ostd::bench
