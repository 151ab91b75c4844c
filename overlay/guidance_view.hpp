#pragma once
// The drilling guidance on the microdisplay (issue 13), drawn by the Renderer over the
// case when DrawParams::guidance is set: the drill's axis in 3-D through the same
// projection as the case, and a target view laid out for the 430×240 display — a
// bullseye with the entry offset (a dot) and the angle offset (a ring), a depth bar, a
// few large figures, and the nerve alarm (a red frame round the display and "NERVE").
// The figures come from daemon/guidance (guidance::Figures); the renderer only draws
// them, so it knows nothing of plans or meshes.
#include <array>
#include <utility>

#include <Eigen/Core>

namespace ostd::overlay {

// guidance::Band, by the case's safety margin m: green ≥ 2 m, amber from m, red < m; in
// guidance::Band's order, so that a static_cast converts one into the other.
enum class GuidanceBand { kGreen, kAmber, kRed };

struct GuidanceView {
  // The drill in the case frame (the frame P_display_marker projects), millimetres: the
  // tip, and the unit direction from the handpiece toward the tip.
  Eigen::Vector3d tip_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
  // The plan's unit axis, entry → apex: the bullseye looks down it, and its right and
  // down are the display's (target_axes).
  Eigen::Vector3d plan_axis = -Eigen::Vector3d::UnitZ();
  double planned_depth_mm = 10;  // |apex − entry|: the depth bar's full length
  // guidance::Figures, as computed: lateral_offset_mm, tilt, angle_deg, depth_mm,
  // depth_remaining_mm, nerve_distance_mm and band.
  Eigen::Vector3d lateral_offset_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d tilt = Eigen::Vector3d::Zero();
  double angle_deg = 0;
  double depth_mm = 0;
  double depth_remaining_mm = 0;
  double nerve_distance_mm = 0;
  GuidanceBand band = GuidanceBand::kGreen;
  // false: the tool is not tracked in this frame; no axis, no dot or ring, the figures
  // read "--", and the alarm is drawn as `alarm` says (guidance::NerveAlarm holds it).
  bool tool_seen = true;
  bool alarm = false;  // guidance::NerveAlarm::active()
};

// Colours (flat, times DrawParams::brightness). Cyan and magenta are the drill's and no
// state or band uses them; the bands reuse the indicator's amber and red.
inline constexpr std::array<float, 3> kDrillRgb = {0.0f, 0.9f, 1.0f};      // axis, dot, bar
inline constexpr std::array<float, 3> kTiltRgb = {1.0f, 0.3f, 1.0f};       // the angle ring
inline constexpr std::array<float, 3> kTargetRgb = {0.55f, 0.55f, 0.55f};  // rings, cross
inline constexpr std::array<float, 3> kFigureRgb = {1.0f, 1.0f, 1.0f};     // the figures
inline constexpr std::array<float, 3> kBandGreenRgb = {0.1f, 1.0f, 0.3f};
inline constexpr std::array<float, 3> kBandAmberRgb = {1.0f, 0.75f, 0.0f};
inline constexpr std::array<float, 3> kBandRedRgb = {1.0f, 0.0f, 0.0f};  // and the alarm
const std::array<float, 3>& band_rgb(GuidanceBand band);

// The drill's axis: a 2 px line from the tip back this far along −direction (the bur and
// the handpiece's line), and a 1 px line at half intensity ahead of the tip for the depth
// still to drill (where the bur ends if pushed on as it points).
inline constexpr double kDrillAxisBackMm = 25.0;

// The bullseye's full scale: its outer ring is this entry offset for the dot and this
// angle for the ring; the inner ring is half of each. Beyond, they stay on the outer ring.
inline constexpr double kTargetFullScaleMm = 2.0;
inline constexpr double kTargetFullScaleDeg = 10.0;

// Where the target view sits on a display (read_pixels' coordinates, top row first), for
// 430×240 and scaled by height/240 for others: the left of the display, below the state
// indicator, since the paper's calibration puts the case low and right.
struct TargetLayout {
  Eigen::Vector2i centre{0, 0};  // the bullseye's centre pixel
  int radius_px = 0;             // its outer ring
  // The depth bar: left column, top row (depth 0: the entry plane), width, and the length
  // that is planned_depth_mm (the apex tick's row is top + length); past the apex it
  // goes on in red for up to kBarOvershootMm.
  int bar_column = 0, bar_row = 0, bar_width = 0, bar_length = 0;
  // The figures' lines: "OFS 1.0", "ANG 5.0", "DEP 3.2" (depth remaining), "NRV 2.4"
  // (nerve distance, in its band's colour), their first line's top-left pixel and pitch.
  int figures_column = 0, figures_row = 0, figures_pitch = 0;
  int frame_px = 0;  // the alarm's red frame at the display's edges
};
inline constexpr double kBarOvershootMm = 2.0;
TargetLayout target_layout(int width, int height);

// The bullseye's right and down in the case frame: unit vectors perpendicular to the
// plan's axis along which the display's right (column) and down (row) lie as seen
// through P, so that a dot to the right means the tip is right of the axis as the
// trainee sees it. Without a usable P (no pose), any perpendicular pair.
std::pair<Eigen::Vector3d, Eigen::Vector3d> target_axes(const Eigen::Matrix<double, 3, 4>& P,
                                                        const Eigen::Vector3d& plan_axis);

// The dot's and the ring's pixels (read_pixels' coordinates) for a view: offsets scaled
// by the full scales above and held to the outer ring. Exposed for tests.
Eigen::Vector2d target_dot_px(const GuidanceView& view, const Eigen::Matrix<double, 3, 4>& P,
                              const TargetLayout& layout);
Eigen::Vector2d target_ring_px(const GuidanceView& view, const Eigen::Matrix<double, 3, 4>& P,
                               const TargetLayout& layout);

}  // namespace ostd::overlay
