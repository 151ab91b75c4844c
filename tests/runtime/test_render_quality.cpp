// The scan's quality against its budget: lowered while a window's median is over it
// (resolution first, then the step), floored, raised back only when the predicted cost
// fits with room, and never above what the case asked for. Times are given, not measured.
#include <gtest/gtest.h>

#include <optional>

#include "daemon/runtime/render_quality.hpp"

namespace ostd::runtime {
namespace {

// A window of pictures that each took `us`; the level it changed to, if any.
std::optional<QualityLevel> window(RenderQuality& q, int64_t us) {
  std::optional<QualityLevel> changed;
  for (int i = 0; i < RenderQuality::kWindow; ++i) {
    const std::optional<QualityLevel> c = q.add(us);
    if (i + 1 < RenderQuality::kWindow) {
      EXPECT_FALSE(c) << "decided before the window was full";
    }
    changed = c;
  }
  return changed;
}

TEST(RenderQuality, WithinTheBudgetNothingChanges) {
  RenderQuality q({1.0f, 0.5f}, 20000);
  EXPECT_FALSE(window(q, 15000));
  EXPECT_EQ(q.level(), (QualityLevel{1.0f, 0.5f}));
  EXPECT_DOUBLE_EQ(q.last_median_us(), 15000);
}

TEST(RenderQuality, TheMedianDecidesNotAnOutlier) {
  RenderQuality q({1.0f, 0.5f}, 20000);
  for (int i = 0; i < RenderQuality::kWindow - 5; ++i) EXPECT_FALSE(q.add(10000));
  for (int i = 0; i < 4; ++i) EXPECT_FALSE(q.add(90000));
  EXPECT_FALSE(q.add(90000)) << "5 slow pictures of 30 are not the median";
}

TEST(RenderQuality, OverBudgetLowersTheResolutionThenTheStepDownToAFloor) {
  RenderQuality q({1.0f, 0.5f}, 10000);
  std::optional<QualityLevel> c = window(q, 40000);
  ASSERT_TRUE(c);
  EXPECT_FLOAT_EQ(c->resolution_scale, 0.8f);
  EXPECT_FLOAT_EQ(c->step_voxels, 0.5f);
  int changes = 1;
  while ((c = window(q, 40000))) {
    ++changes;
    ASSERT_LT(changes, 30) << "never reached the floor";
  }
  EXPECT_TRUE(q.at_floor());
  EXPECT_FLOAT_EQ(q.level().resolution_scale, RenderQuality::kMinScale);
  EXPECT_FLOAT_EQ(q.level().step_voxels, RenderQuality::kMaxStep);
  // The resolution went down to its floor before the step grew.
  EXPECT_GE(changes, 7);
}

TEST(RenderQuality, RoomRaisesItBackButNeverAboveTheCase) {
  RenderQuality q({0.5f, 1.0f}, 10000);
  ASSERT_TRUE(window(q, 30000));  // 0.4 of the resolution
  ASSERT_TRUE(window(q, 30000));  // 0.32
  // At 9 ms (cost 0.32² per unit step), raising to 0.4 predicts 9 × 1.5625 = 14 ms: over
  // 75 % of the budget, so it stays.
  EXPECT_FALSE(window(q, 9000));
  // At 3 ms it goes up one level at a time, to the case's 0.5 and no further.
  std::optional<QualityLevel> c = window(q, 3000);
  ASSERT_TRUE(c);
  EXPECT_FLOAT_EQ(c->resolution_scale, 0.4f);
  c = window(q, 3000);
  ASSERT_TRUE(c);
  EXPECT_FLOAT_EQ(c->resolution_scale, 0.5f);
  EXPECT_FALSE(window(q, 1000)) << "above what the case asked for";
  EXPECT_EQ(q.level(), (QualityLevel{0.5f, 1.0f}));
}

TEST(RenderQuality, TheStepComesBackBeforeTheResolution) {
  RenderQuality q({0.25f, 0.5f}, 10000);
  ASSERT_EQ(window(q, 30000), (QualityLevel{0.25f, 0.625f}));
  const std::optional<QualityLevel> c = window(q, 1000);
  ASSERT_TRUE(c);
  EXPECT_FLOAT_EQ(c->step_voxels, 0.5f);
  EXPECT_FLOAT_EQ(c->resolution_scale, 0.25f);
}

}  // namespace
}  // namespace ostd::runtime
