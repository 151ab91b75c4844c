#pragma once
// Draws a case's objects with a calibrated projection. The projection comes in as one
// 3×4 matrix P (display pixels ← marker millimetres, OpenCV pixel convention: the
// centre of the top-left pixel is (0, 0)), so the renderer needs to know nothing of how
// it was made: K_c M' from the paper's Eq. 11, or a SPAAM projection.
#include <array>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "overlay/display.hpp"
#include "overlay/mesh.hpp"

namespace ostd::overlay {

struct SceneObject {
  std::string name;
  Mesh mesh;
  Eigen::Vector4f rgba{1, 1, 1, 1};
  bool lit = true;  // false: drawn in its flat colour, exactly (for tests and labels)
  Eigen::Matrix4d T_marker_object = Eigen::Matrix4d::Identity();
};

enum class TrackingState { kTracking, kLost };

struct DrawParams {
  // display pixels ← marker mm; its third row gives the depth in millimetres up to the
  // positive scale of its rotation part.
  Eigen::Matrix<double, 3, 4> P_display_marker = Eigen::Matrix<double, 3, 4>::Zero();
  TrackingState state = TrackingState::kLost;  // kLost: nothing of the case is drawn
  double brightness = 1.0;                     // 0..1, multiplies every colour
};

class Renderer {
 public:
  // Uploads the objects' meshes; `display` must outlive the renderer.
  Renderer(Display& display, const std::vector<SceneObject>& objects);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Clears to black (black is transparent on an optical see-through display) and draws.
  void draw(const DrawParams& params);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The 4×4 GL clip-space matrix for P on a width×height viewport, with depth mapped
// from [near_mm, far_mm]. Exposed for tests.
Eigen::Matrix4d clip_from_projection(const Eigen::Matrix<double, 3, 4>& P, int width, int height,
                                     double near_mm, double far_mm);

}  // namespace ostd::overlay
