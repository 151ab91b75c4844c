#include "daemon/runtime/render_quality.hpp"

#include <algorithm>

namespace ostd::runtime {
namespace {

// Each step down: 0.8 of the resolution along each axis (0.64 of the rays), or a 1.25×
// longer step. The cost of a level is taken as rays × samples per ray.
constexpr float kScaleFactor = 0.8f;
constexpr float kStepFactor = 1.25f;
// A step up is taken only when its predicted cost is under this share of the budget, so
// that the level does not swing between two neighbours.
constexpr double kRaiseBelow = 0.75;

double cost(const QualityLevel& l) {
  return static_cast<double>(l.resolution_scale) * l.resolution_scale / l.step_voxels;
}

}  // namespace

RenderQuality::RenderQuality(QualityLevel asked, double budget_us)
    : asked_(asked), level_(asked), budget_us_(budget_us) {
  window_.reserve(kWindow);
}

std::optional<QualityLevel> RenderQuality::add(int64_t draw_us) {
  window_.push_back(draw_us);
  if (static_cast<int>(window_.size()) < kWindow) return std::nullopt;
  std::nth_element(window_.begin(), window_.begin() + kWindow / 2, window_.end());
  const double median = static_cast<double>(window_[kWindow / 2]);
  window_.clear();
  last_median_us_ = median;
  at_floor_ = false;

  QualityLevel next = level_;
  if (median > budget_us_) {
    if (next.resolution_scale > kMinScale) {
      next.resolution_scale = std::max(kMinScale, next.resolution_scale * kScaleFactor);
    } else if (next.step_voxels < kMaxStep) {
      next.step_voxels = std::min(kMaxStep, next.step_voxels * kStepFactor);
    } else {
      at_floor_ = true;
      return std::nullopt;
    }
  } else {
    // Back up in the reverse order: the step first, then the resolution.
    // Within 1 % of the case's own level is that level (the factors do not multiply back
    // to it exactly).
    if (next.step_voxels > asked_.step_voxels) {
      next.step_voxels = next.step_voxels / kStepFactor;
      if (next.step_voxels < asked_.step_voxels * 1.01f) next.step_voxels = asked_.step_voxels;
    } else if (next.resolution_scale < asked_.resolution_scale) {
      next.resolution_scale = next.resolution_scale / kScaleFactor;
      if (next.resolution_scale > asked_.resolution_scale * 0.99f)
        next.resolution_scale = asked_.resolution_scale;
    } else {
      return std::nullopt;  // as the case asked
    }
    // The time scales with the cost, the rest of the picture (meshes, present) included,
    // which makes the prediction cautious.
    if (median * cost(next) / cost(level_) > kRaiseBelow * budget_us_) return std::nullopt;
  }
  level_ = next;
  return level_;
}

}  // namespace ostd::runtime
