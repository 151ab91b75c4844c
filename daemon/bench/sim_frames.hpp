#pragma once
// Simulated frames for the benchmarks: the sim's exact renderer (capture::SimScene) with
// the image degradations of a webcam applied afterwards, so that one rendering of a
// table position serves every condition and every noise draw.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "daemon/capture/sim_scene.hpp"
#include "daemon/config/case.hpp"
#include "daemon/config/config.hpp"
#include "daemon/model/camera.hpp"

namespace ostd::bench {

// What the camera adds to the scene. Blur lengths are given for the 640×480 camera and
// scale with the focal length, so that one physical defocus or motion is compared.
struct ImageCondition {
  std::string name;
  double noise_sigma = 0.0;       // Gaussian sensor noise, grey levels
  double defocus_sigma_px = 0.0;  // Gaussian point spread
  double motion_blur_px = 0.0;    // the marker's travel during the exposure, horizontal
  double exposure = 1.0;          // gain; above 1 the white clips at 255
  double gradient = 0.0;          // light falls from ×(1 + g) at the left to ×(1 − g)
};

struct CameraSetup {
  std::string name;  // "640x480"
  int width = 0, height = 0;
  config::SimConfig sim;  // intrinsics for this size; the rest is the experiment's
};
// The sim's camera scaled to width × height: focal length and principal point by
// width / 640, then cropped symmetrically to the height (a 16:9 mode of a 4:3 sensor
// keeps square pixels and cuts rows). 640×480 is the sim's camera as it is.
CameraSetup scaled_camera(const config::SimConfig& sim, int width, int height);

// The sim's truth camera as the tracker's model.
model::Intrinsics intrinsics_of(const config::SimConfig& sim);
model::Distortion distortion_of(const config::SimConfig& sim);

class ConditionedSim {
 public:
  // `layout` empty: the one marker of `tracking`; else the case's markers, and the poses
  // are then the case frame's.
  ConditionedSim(const CameraSetup& camera, const config::TrackingConfig& tracking,
                 const std::vector<config::LayoutMarker>& layout = {});

  // The grey frame (CV_8UC1) with the table at `table_step` under `condition`; the
  // noise is drawn from `seed` alone. The truth is pose(table_step): a motion blur is
  // centred on it, i.e. the pose is the one at mid-exposure.
  void frame(int table_step, const ImageCondition& condition, uint64_t seed, cv::Mat& gray);
  Eigen::Matrix4d pose(int table_step) const;
  const capture::SimCamera& camera() const { return scene_.camera(); }
  // Pixels of this camera per pixel of the 640×480 one.
  double pixel_scale() const { return pixel_scale_; }

 private:
  CameraSetup setup_;
  capture::SimScene scene_;
  double pixel_scale_ = 1.0;
  std::map<int, cv::Mat> radiance_;  // per table step, exposure 1
  cv::Mat work_, blurred_, noise_, ramp_;
};

}  // namespace ostd::bench
