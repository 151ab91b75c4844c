#pragma once
// Keeps the scan's ray casting within the frame's budget: from the time each picture takes
// to draw and present, lowers the quality (the resolution the rays are cast at first, then
// the ray's step) while the median is over the budget, and raises it back, never above
// what the case asked for, when the cost it predicts fits well within. Pure arithmetic on
// the times it is given; the frame loop applies the levels to the renderer.
#include <cstdint>
#include <optional>
#include <vector>

namespace ostd::runtime {

struct QualityLevel {
  float resolution_scale = 1.0f;  // share of the display's pixels along each axis
  float step_voxels = 0.5f;       // the ray's step

  bool operator==(const QualityLevel&) const = default;
};

class RenderQuality {
 public:
  // `asked`: the case's own quality, the best this ever draws at. `budget_us`: what a
  // picture may take to draw and present.
  RenderQuality(QualityLevel asked, double budget_us);

  // One picture's time; every kWindow pictures, the level to change to, if any.
  std::optional<QualityLevel> add(int64_t draw_us);
  const QualityLevel& level() const { return level_; }
  double budget_us() const { return budget_us_; }
  // The median of the last window of pictures that decided, µs (0 before the first).
  double last_median_us() const { return last_median_us_; }
  // True when the last window was over budget at the lowest quality there is.
  bool at_floor() const { return at_floor_; }

  static constexpr int kWindow = 30;
  static constexpr float kMinScale = 0.25f;
  static constexpr float kMaxStep = 2.0f;

 private:
  QualityLevel asked_, level_;
  double budget_us_;
  std::vector<int64_t> window_;
  double last_median_us_ = 0;
  bool at_floor_ = false;
};

}  // namespace ostd::runtime
