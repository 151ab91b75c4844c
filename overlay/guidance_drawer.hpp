#pragma once
// Draws a GuidanceView (overlay/guidance_view.hpp) for the Renderer. Internal to the
// overlay library; made and used with the display's GL context current.
#include <GLES3/gl3.h>

#include <array>
#include <vector>

#include <Eigen/Core>

#include "overlay/guidance_view.hpp"
#include "overlay/text_layer.hpp"

namespace ostd::overlay {

class GuidanceDrawer {
 public:
  GuidanceDrawer();  // throws ostd::Error when a program does not build
  ~GuidanceDrawer();
  GuidanceDrawer(const GuidanceDrawer&) = delete;
  GuidanceDrawer& operator=(const GuidanceDrawer&) = delete;

  // Over whatever is drawn, on a width×height display. `case_pose`: P holds this frame's
  // pose of the case; without it the axis is not drawn (it would have nowhere to go).
  void draw(const GuidanceView& view, const Eigen::Matrix<double, 3, 4>& P, bool case_pose,
            int width, int height, float brightness);

 private:
  // Triangles in pixel coordinates (read_pixels' convention), one colour a batch.
  struct Batch {
    std::array<float, 3> rgb{};
    std::vector<float> xy;  // pixel x, y per vertex, three vertices a triangle
  };
  Batch& batch(const std::array<float, 3>& rgb, float intensity);
  void quad(Batch& b, const Eigen::Vector2d& p0, const Eigen::Vector2d& p1, double width_px);
  void rect(Batch& b, double column, double row, double width, double height);
  void ring(Batch& b, const Eigen::Vector2d& centre, double radius, double width_px);
  void disc(Batch& b, const Eigen::Vector2d& centre, double radius);
  void flush(int width, int height);

  GLuint program_ = 0;
  GLuint vertex_array_ = 0;
  GLuint vertex_buffer_ = 0;
  GLint u_rgb_ = -1;
  std::vector<Batch> batches_;
  std::vector<float> ndc_;  // reused every frame
  TextLayer text_;
  // OFS, ANG, DEP, NRV, and NERVE.
  std::array<TextLayer::Slot, 5> slots_{};
};

}  // namespace ostd::overlay
