#pragma once
// Draws a case's objects with a calibrated projection. The projection comes in as one
// 3×4 matrix P (display pixels ← marker millimetres, OpenCV pixel convention: the
// centre of the top-left pixel is (0, 0)), so the renderer needs to know nothing of how
// it was made: K_c M' from the paper's Eq. 11, or a SPAAM projection.
#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "overlay/display.hpp"
#include "overlay/guidance_view.hpp"
#include "overlay/mesh.hpp"
#include "overlay/volume_renderer.hpp"

namespace ostd::overlay {

struct SceneObject {
  std::string name;
  Mesh mesh;
  Eigen::Vector4f rgba{1, 1, 1, 1};
  bool lit = true;  // false: drawn in its flat colour, exactly (for tests and labels)
  Eigen::Matrix4d T_marker_object = Eigen::Matrix4d::Identity();
};

// A scan drawn with the objects: the grid placed in the case frame and how to draw it.
struct SceneVolume {
  VolumeImage image;
  VolumeRenderOptions options;
};

// How far the frame's pose can be trusted, and so what the trainee sees. The two states
// short of kTracking show a small indicator in the top-left corner, so an overlay that is
// dim or missing reads as "tracking is unsure / lost" rather than as a broken box.
enum class TrackingState {
  kTracking,       // the case as it is, no indicator: a clean view
  kLowConfidence,  // an ambiguous pose, a large reprojection error, one tiny marker, ...:
                   // the case at kLowConfidenceIntensity, and an amber indicator
  kLost,           // no pose: the case is not drawn, a red indicator is
  kNoCamera,       // no camera frames at all: as kLost, and DrawParams::message says why
};

// The case's intensity with kLowConfidence, relative to kTracking. Dimmed rather than
// hidden: a pose that is probably right is still worth seeing, and a confidence that
// flickers at the threshold then does not make the overlay blink. Dim enough that the
// real jaw visibly dominates, so the trainee does not cut by a pose that may be off.
inline constexpr double kLowConfidenceIntensity = 0.5;

// The state indicator: a filled square in the top-left corner, this share of the
// display's height on a side (10 px on the 430×240 microdisplay) but never smaller than
// kIndicatorMinPx, so it stays easy to see without covering much of the view, and inset
// by its own size from both edges, so it reads as a mark of its own rather than as a lit
// border. Its colours are flat (unlit), times DrawParams::brightness like the case's;
// amber and red for their everyday meanings, caution and stop.
inline constexpr double kIndicatorHeightShare = 0.04;
inline constexpr int kIndicatorMinPx = 6;
inline constexpr std::array<float, 3> kLowConfidenceRgb = {1.0f, 0.75f, 0.0f};  // amber
inline constexpr std::array<float, 3> kLostRgb = {1.0f, 0.0f, 0.0f};            // red

// The indicator's square in read_pixels' coordinates (top row first). Exposed for tests.
struct IndicatorRect {
  int column = 0;  // left edge
  int row = 0;     // top edge
  int size = 0;    // width and height in pixels
};
IndicatorRect indicator_rect(int display_height);

struct DrawParams {
  // display pixels ← marker mm; its third row gives the depth in millimetres up to the
  // positive scale of its rotation part.
  Eigen::Matrix<double, 3, 4> P_display_marker = Eigen::Matrix<double, 3, 4>::Zero();
  TrackingState state = TrackingState::kLost;  // kLost: no case, the red indicator
  double brightness = 1.0;                     // 0..1, multiplies every colour
  // false: no state indicator in any state (e.g. for recording clean pictures).
  bool show_state_indicator = true;
  // Lines of text ('\n' between them) in white, times brightness, right of the indicator:
  // e.g. why there is no camera. Drawn into a texture only when the text changes, so
  // a message that stays costs one quad a frame.
  std::string message{};
  // Where the message goes: top left (right of the indicator), or bottom left, e.g. to
  // keep it off a crosshair in the top half.
  bool message_at_bottom = false;
  // A crosshair centred on this display pixel (read_pixels' coordinates): the target a
  // wearer lines up with the marked point while recalibrating. Flat kCrosshairRgb times
  // brightness, drawn over the case.
  std::optional<Eigen::Vector2i> crosshair_px{};
  // true: the case is not drawn whatever the state (the indicator still is).
  bool hide_case = false;
  // The drilling guidance over the case (overlay/guidance_view.hpp): the drill's axis
  // through P_display_marker while the case has a pose, the target view and the nerve
  // alarm in any state. Unset: none of it, as before issue 13.
  std::optional<GuidanceView> guidance{};
};

// The crosshair: a horizontal and a vertical line one pixel wide through its centre
// pixel, reaching kCrosshairArmPx beyond it on each side, in green, which neither state
// colour uses and which reads well against the jaw model's white.
inline constexpr int kCrosshairArmPx = 10;
inline constexpr std::array<float, 3> kCrosshairRgb = {0.0f, 1.0f, 0.0f};

// The message's first line starts here (read_pixels' coordinates), and its letters are
// about this share of the display's height tall. Exposed for tests.
IndicatorRect message_origin(int display_height);
// The same for a message at the bottom: its last line ends this far above the bottom
// edge (the indicator's inset), so `row` is the bottom edge of the text, not its top.
IndicatorRect message_bottom_origin(int display_height);
inline constexpr double kMessageHeightShare = 0.045;

class Renderer {
 public:
  // Uploads the objects' meshes and the volume; `display` must outlive the renderer.
  Renderer(Display& display, const std::vector<SceneObject>& objects,
           const std::optional<SceneVolume>& volume = std::nullopt);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Clears to black (black is transparent on an optical see-through display) and draws.
  void draw(const DrawParams& params);

  // The volume's renderer, to change its quality (step, resolution); null without one.
  VolumeRenderer* volume();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The 4×4 GL clip-space matrix for P on a width×height viewport, with depth mapped
// from [near_mm, far_mm]. Exposed for tests.
Eigen::Matrix4d clip_from_projection(const Eigen::Matrix<double, 3, 4>& P, int width, int height,
                                     double near_mm, double far_mm);

}  // namespace ostd::overlay
