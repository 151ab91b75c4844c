// Short and long presses from one button's edges, on exact timestamps (microseconds).
#include <gtest/gtest.h>

#include "daemon/controls/press_detector.hpp"

namespace ostd::controls {
namespace {

constexpr int64_t kDebounce = 20'000;
constexpr int64_t kLong = 1'000'000;

TEST(PressDetector, AReleaseBeforeTheLongTimeIsAShortPress) {
  PressDetector d(kDebounce, kLong);
  EXPECT_FALSE(d.edge(true, 100'000));
  EXPECT_TRUE(d.held());
  EXPECT_FALSE(d.tick(500'000));
  const std::optional<Press> p = d.edge(false, 300'000);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->kind, PressKind::kShort);
  EXPECT_EQ(p->t_us, 300'000);
  EXPECT_FALSE(d.held());
}

TEST(PressDetector, HoldingIsALongPressWhenTheTimeIsReachedNotAtTheRelease) {
  PressDetector d(kDebounce, kLong);
  d.edge(true, 0);
  EXPECT_FALSE(d.tick(999'999));
  const std::optional<Press> p = d.tick(1'200'000);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->kind, PressKind::kLong);
  EXPECT_EQ(p->t_us, 1'000'000) << "dated when the long time was reached";
  EXPECT_FALSE(d.tick(2'000'000)) << "once per press";
  EXPECT_FALSE(d.edge(false, 3'000'000)) << "and its release is not a short press";
}

TEST(PressDetector, ALongPressReleasedBetweenTwoTicksIsStillLong) {
  PressDetector d(kDebounce, kLong);
  d.edge(true, 0);
  const std::optional<Press> p = d.edge(false, 1'500'000);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->kind, PressKind::kLong);
}

TEST(PressDetector, ABounceShorterThanTheDebounceIsNothing) {
  PressDetector d(kDebounce, kLong);
  d.edge(true, 0);
  EXPECT_FALSE(d.edge(false, 5'000));
  EXPECT_FALSE(d.edge(false, 6'000)) << "a second release edge changes nothing";
}

TEST(PressDetector, AButtonHeldAtStartIsNotAPress) {
  PressDetector d(kDebounce, kLong);
  d.reset(true, 0);
  EXPECT_FALSE(d.tick(5'000'000));
  EXPECT_FALSE(d.edge(false, 6'000'000));
  d.edge(true, 7'000'000);
  const std::optional<Press> p = d.edge(false, 7'100'000);
  ASSERT_TRUE(p) << "the next press counts";
  EXPECT_EQ(p->kind, PressKind::kShort);
}

TEST(PressDetector, ALostReleaseDoesNotRestartThePress) {
  PressDetector d(kDebounce, kLong);
  d.edge(true, 0);
  EXPECT_FALSE(d.edge(true, 400'000));  // the release in between was lost
  const std::optional<Press> p = d.edge(true, 1'100'000);
  ASSERT_TRUE(p) << "held since the first press edge";
  EXPECT_EQ(p->kind, PressKind::kLong);
}

}  // namespace
}  // namespace ostd::controls
