// The pose filter on synthetic marker poses with seeded noise and synthetic 30 fps
// timestamps: jitter at rest, lag in motion, prediction, restarts and edge cases.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "daemon/common/error.hpp"
#include "daemon/tracking/pose_filter.hpp"

// Counts heap allocations so that a test can show update() and predict() make none.
namespace {
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
// Not inlined: GCC would otherwise see free() on a pointer from operator new where a
// constructor's unwinding path deletes it, and warn (-Wmismatched-new-delete).
[[gnu::noinline]] void operator delete(void* p) noexcept {
  std::free(p);
}
[[gnu::noinline]] void operator delete(void* p, std::size_t /*size*/) noexcept {
  std::free(p);
}

namespace ostd::tracking {
namespace {

constexpr int64_t kFrameUs = 33333;  // 30 fps
constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

// The noise of the brief: per axis, σ 0.05 mm in translation and 0.1° in rotation.
constexpr double kSigmaMm = 0.05;
constexpr double kSigmaRad = 0.1 * kDeg;

// A marker 400 mm in front of the camera, tilted: where the case sits on the box.
const Eigen::Vector3d kP0(10.0, -20.0, 400.0);
const Eigen::Quaterniond kQ0(Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()));

Eigen::Matrix4d pose(const Eigen::Vector3d& p, const Eigen::Quaterniond& q) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = q.toRotationMatrix();
  T.topRightCorner<3, 1>() = p;
  return T;
}

Eigen::Vector3d translation(const Eigen::Matrix4d& T) {
  return T.topRightCorner<3, 1>();
}

// Rotation vector of R_a^T R_b, in a's frame.
Eigen::Vector3d rotation_error(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  const Eigen::AngleAxisd d(
      Eigen::Matrix3d(a.topLeftCorner<3, 3>().transpose() * b.topLeftCorner<3, 3>()));
  return d.angle() * d.axis();
}

double rotation_error_deg(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  return rotation_error(a, b).norm() / kDeg;
}

class Noise {
 public:
  explicit Noise(unsigned seed) : rng_(seed) {}
  Eigen::Matrix4d apply(const Eigen::Matrix4d& T, double sigma_mm, double sigma_rad) {
    const Eigen::Vector3d dp(n_(rng_), n_(rng_), n_(rng_));
    const Eigen::Vector3d dr(n_(rng_), n_(rng_), n_(rng_));
    Eigen::Matrix4d out = T;
    out.topRightCorner<3, 1>() += sigma_mm * dp;
    const Eigen::Vector3d r = sigma_rad * dr;
    out.topLeftCorner<3, 3>() =
        T.topLeftCorner<3, 3>() * Eigen::AngleAxisd(r.norm(), r.normalized()).toRotationMatrix();
    return out;
  }

 private:
  std::mt19937 rng_;
  std::normal_distribution<double> n_{0.0, 1.0};
};

// sqrt of the summed per-axis variances of a set of 3-vectors.
double spread(const std::vector<Eigen::Vector3d>& xs) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& x : xs) mean += x;
  mean /= static_cast<double>(xs.size());
  double sum = 0.0;
  for (const auto& x : xs) sum += (x - mean).squaredNorm();
  return std::sqrt(sum / static_cast<double>(xs.size()));
}

// The steady lag of a first-order low-pass of cutoff fc behind a ramp of slope v is
// v·tau = v/(2π fc), exactly also for the sampled filter (alpha = Te/(Te + tau)); the
// One Euro cutoff at the (exactly estimated) speed v is min_cutoff + beta·v.
double theoretical_lag(double v, double min_cutoff_hz, double beta) {
  return v / (2.0 * kPi * (min_cutoff_hz + beta * v));
}

// Equal to rounding: the filter's output is rebuilt from a unit quaternion.
bool near(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  return (a - b).cwiseAbs().maxCoeff() < 1e-12 * std::max(1.0, b.cwiseAbs().maxCoeff());
}

void expect_rigid(const Eigen::Matrix4d& T) {
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
  EXPECT_TRUE(T.row(3) == Eigen::RowVector4d(0, 0, 0, 1));
}

// --- jitter at rest -------------------------------------------------------------------

struct Jitter {
  double raw_mm, filtered_mm, raw_deg, filtered_deg;
};

Jitter static_jitter(const PoseFilterOptions& options, const Eigen::Quaterniond& q_true,
                     unsigned seed) {
  PoseFilter filter(options);
  Noise noise(seed);
  const Eigen::Matrix4d truth = pose(kP0, q_true);
  std::vector<Eigen::Vector3d> raw_p, filt_p, raw_r, filt_r;
  const int frames = 1800;  // 60 s
  const int settle = 90;    // 3 s, about 20 time constants of the 1 Hz rest cutoff
  for (int i = 0; i < frames; ++i) {
    const Eigen::Matrix4d measured = noise.apply(truth, kSigmaMm, kSigmaRad);
    const Eigen::Matrix4d filtered = filter.update(measured, i * kFrameUs);
    if (i < settle) continue;
    raw_p.push_back(translation(measured));
    filt_p.push_back(translation(filtered));
    raw_r.push_back(rotation_error(truth, measured));
    filt_r.push_back(rotation_error(truth, filtered));
  }
  return {spread(raw_p), spread(filt_p), spread(raw_r) / kDeg, spread(filt_r) / kDeg};
}

TEST(PoseFilter, CutsTheJitterOfAStaticMarkerToUnder40Percent) {
  const Jitter j = static_jitter({}, kQ0, 1);
  std::printf(
      "static jitter: translation raw %.4f mm filtered %.4f mm (%.0f %%), "
      "rotation raw %.4f deg filtered %.4f deg (%.0f %%)\n",
      j.raw_mm, j.filtered_mm, 100 * j.filtered_mm / j.raw_mm, j.raw_deg, j.filtered_deg,
      100 * j.filtered_deg / j.raw_deg);
  // The raw spread is the noise put in: √3·σ.
  EXPECT_NEAR(j.raw_mm, std::sqrt(3.0) * kSigmaMm, 0.005);
  EXPECT_NEAR(j.raw_deg, std::sqrt(3.0) * 0.1, 0.01);
  EXPECT_LT(j.filtered_mm, 0.40 * j.raw_mm);
  EXPECT_LT(j.filtered_deg, 0.40 * j.raw_deg);
  // A fixed 1 Hz low-pass at 30 fps keeps sqrt(alpha/(2 - alpha)) = 31 % of white noise;
  // the adaptive part may add only a little to that at rest.
  EXPECT_GT(j.filtered_mm, 0.28 * j.raw_mm);
}

TEST(PoseFilter, JitterGoalHoldsForOtherNoiseSeeds) {
  for (unsigned seed = 2; seed < 6; ++seed) {
    const Jitter j = static_jitter({}, kQ0, seed);
    EXPECT_LT(j.filtered_mm, 0.40 * j.raw_mm) << "seed " << seed;
    EXPECT_LT(j.filtered_deg, 0.40 * j.raw_deg) << "seed " << seed;
  }
}

// --- lag in motion --------------------------------------------------------------------

// Constant velocity along a direction across the camera's view, with or without noise;
// returns the mean lag over the last second of two.
double translation_lag_mm(const PoseFilterOptions& options, double speed_mm_s, bool noisy) {
  PoseFilter filter(options);
  Noise noise(7);
  const Eigen::Vector3d dir = Eigen::Vector3d(1.0, 0.3, -0.1).normalized();
  double sum = 0.0;
  int n = 0;
  for (int i = 0; i < 60; ++i) {
    const int64_t t = i * kFrameUs;
    const Eigen::Matrix4d truth = pose(kP0 + dir * speed_mm_s * (t * 1e-6), kQ0);
    const Eigen::Matrix4d measured = noisy ? noise.apply(truth, kSigmaMm, kSigmaRad) : truth;
    const Eigen::Matrix4d filtered = filter.update(measured, t);
    if (i >= 30) {
      // The lag is the part along the motion; noise averages out of it.
      sum += (translation(truth) - translation(filtered)).dot(dir);
      ++n;
    }
  }
  return sum / n;
}

TEST(PoseFilter, LagsLessThan1mmAt100mmPerSecond) {
  const PoseFilterOptions o;
  const double lag = translation_lag_mm(o, 100.0, false);
  const double lag_noisy = translation_lag_mm(o, 100.0, true);
  PoseFilterOptions fixed;
  fixed.beta_translation = 0.0;
  const double lag_fixed = translation_lag_mm(fixed, 100.0, false);
  const double expected = theoretical_lag(100.0, o.min_cutoff_hz, o.beta_translation);
  std::printf(
      "lag at 100 mm/s: %.3f mm (noisy %.3f, theory %.3f), fixed %.1f Hz "
      "low-pass %.2f mm\n",
      lag, lag_noisy, expected, o.min_cutoff_hz, lag_fixed);
  // Default betas: cutoff 1 + 0.2·100 = 21 Hz, lag 100/(2π·21) = 0.758 mm.
  EXPECT_NEAR(lag, expected, 0.01 * expected);
  EXPECT_LT(lag, 1.0);
  EXPECT_LT(lag_noisy, 1.0);
  EXPECT_GT(lag_noisy, 0.5);
  // The fixed low-pass at the rest cutoff: 100/(2π·1) = 15.9 mm, 21 times more.
  EXPECT_NEAR(lag_fixed, theoretical_lag(100.0, o.min_cutoff_hz, 0.0), 0.2);
  EXPECT_LT(lag, lag_fixed / 15.0);
}

// Rotation at a constant rate about a fixed axis (in the marker frame); the truth
// passes rotation angles far beyond 90°. Returns the mean lag in degrees.
double rotation_lag_deg(const PoseFilterOptions& options, double rate_rad_s, bool noisy) {
  PoseFilter filter(options);
  Noise noise(8);
  const Eigen::Vector3d axis = Eigen::Vector3d(0.2, 1.0, 0.1).normalized();
  double sum = 0.0;
  int n = 0;
  for (int i = 0; i < 60; ++i) {
    const int64_t t = i * kFrameUs;
    const Eigen::Quaterniond q =
        kQ0 * Eigen::Quaterniond(Eigen::AngleAxisd(rate_rad_s * t * 1e-6, axis));
    const Eigen::Matrix4d truth = pose(kP0, q);
    const Eigen::Matrix4d measured = noisy ? noise.apply(truth, kSigmaMm, kSigmaRad) : truth;
    const Eigen::Matrix4d filtered = filter.update(measured, t);
    if (i >= 30) {
      // Filtered behind truth: the error from filtered to truth points along +axis.
      sum += rotation_error(filtered, truth).dot(axis);
      ++n;
    }
  }
  return sum / n / kDeg;
}

TEST(PoseFilter, LagsLessThanHalfADegreeAt60DegreesPerSecond) {
  const PoseFilterOptions o;
  const double rate = 60.0 * kDeg;
  const double lag = rotation_lag_deg(o, rate, false);
  const double lag_noisy = rotation_lag_deg(o, rate, true);
  PoseFilterOptions fixed;
  fixed.beta_rotation = 0.0;
  const double lag_fixed = rotation_lag_deg(fixed, rate, false);
  const double expected = theoretical_lag(rate, o.min_cutoff_hz, o.beta_rotation) / kDeg;
  std::printf(
      "lag at 60 deg/s: %.3f deg (noisy %.3f, theory %.3f), fixed %.1f Hz "
      "low-pass %.2f deg\n",
      lag, lag_noisy, expected, o.min_cutoff_hz, lag_fixed);
  // Default betas: cutoff 1 + 20·1.047 = 21.9 Hz, lag 60°/(2π·21.9) = 0.435°.
  EXPECT_NEAR(lag, expected, 0.01 * expected);
  EXPECT_LT(lag, 0.5);
  EXPECT_LT(lag_noisy, 0.5);
  EXPECT_GT(lag_noisy, 0.3);
  // Fixed 1 Hz: 60°/(2π) = 9.55°.
  EXPECT_NEAR(lag_fixed, theoretical_lag(rate, o.min_cutoff_hz, 0.0) / kDeg, 0.2);
  EXPECT_LT(lag, lag_fixed / 15.0);
}

TEST(PoseFilter, ReportsTheSpeedsItAdaptsTo) {
  PoseFilter filter;
  const Eigen::Vector3d v(60.0, 0.0, 80.0);  // 100 mm/s
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 1, 0).normalized();
  for (int i = 0; i < 30; ++i) {
    const double t = i * kFrameUs * 1e-6;
    filter.update(pose(kP0 + v * t, kQ0 * Eigen::Quaterniond(Eigen::AngleAxisd(2.0 * t, axis))),
                  i * kFrameUs);
  }
  EXPECT_NEAR(filter.linear_speed_mm_s(), 100.0, 1e-6);
  EXPECT_NEAR(filter.angular_speed_rad_s(), 2.0, 1e-6);
}

// The marker found again while the head moves: the velocity starts at the first
// difference, so the lag is at its steady value from the second frame, not after the
// ~160 ms it takes the 1 Hz velocity low-pass to rise from 0.
TEST(PoseFilter, CatchesUpAtOnceWhenTrackingStartsInMotion) {
  PoseFilter filter;
  const Eigen::Vector3d v(100.0, 0.0, 0.0);
  const double bound = theoretical_lag(100.0, 1.0, filter.options().beta_translation);
  for (int i = 0; i < 10; ++i) {
    const Eigen::Matrix4d truth = pose(kP0 + v * (i * kFrameUs * 1e-6), kQ0);
    const Eigen::Matrix4d filtered = filter.update(truth, 5'000'000 + i * kFrameUs);
    EXPECT_LT((translation(truth) - translation(filtered)).norm(), bound * 1.001) << i;
  }
}

// --- prediction -----------------------------------------------------------------------

TEST(PoseFilter, PredictionIsCloserToTheFutureTruthThanTheFilteredPose) {
  PoseFilter filter;
  Noise noise(11);
  const Eigen::Vector3d v = Eigen::Vector3d(1.0, -0.5, 0.2).normalized() * 100.0;
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, 1.0, 0.0).normalized();
  const double rate = 60.0 * kDeg;
  const auto truth_at = [&](int64_t t) {
    const double s = t * 1e-6;
    return pose(kP0 + v * s, kQ0 * Eigen::Quaterniond(Eigen::AngleAxisd(rate * s, axis)));
  };
  constexpr int64_t kAhead = 40'000;
  double filt_mm = 0, pred_mm = 0, filt_deg = 0, pred_deg = 0;
  int n = 0;
  for (int i = 0; i < 150; ++i) {
    const int64_t t = i * kFrameUs;
    const Eigen::Matrix4d filtered =
        filter.update(noise.apply(truth_at(t), kSigmaMm, kSigmaRad), t);
    const Eigen::Matrix4d predicted = filter.predict(t + kAhead);
    if (i < 30) continue;
    const Eigen::Matrix4d future = truth_at(t + kAhead);
    filt_mm += (translation(future) - translation(filtered)).norm();
    pred_mm += (translation(future) - translation(predicted)).norm();
    filt_deg += rotation_error_deg(future, filtered);
    pred_deg += rotation_error_deg(future, predicted);
    ++n;
  }
  filt_mm /= n;
  pred_mm /= n;
  filt_deg /= n;
  pred_deg /= n;
  std::printf(
      "40 ms ahead at 100 mm/s and 60 deg/s: translation %.3f mm unpredicted, "
      "%.3f mm predicted (x%.1f); rotation %.3f deg unpredicted, %.3f deg "
      "predicted (x%.1f)\n",
      filt_mm, pred_mm, filt_mm / pred_mm, filt_deg, pred_deg, filt_deg / pred_deg);
  // Unpredicted: filter lag + 40 ms of motion = 0.76 + 4 mm and 0.44° + 2.4°. Predicted:
  // the filter lag alone is left, which the prediction cannot know about.
  EXPECT_LT(pred_mm, filt_mm / 5.0);
  EXPECT_LT(pred_deg, filt_deg / 5.0);
  EXPECT_LT(pred_mm, 1.0);
  EXPECT_LT(pred_deg, 0.5);
}

TEST(PoseFilter, PredictionIsClampedAtMaxPrediction) {
  PoseFilter filter;
  const Eigen::Vector3d v(100.0, 0.0, 0.0);
  const Eigen::Vector3d axis(0.0, 0.0, 1.0);
  int64_t t = 0;
  Eigen::Matrix4d filtered;
  for (int i = 0; i < 60; ++i) {
    t = i * kFrameUs;
    const double s = t * 1e-6;
    filtered =
        filter.update(pose(kP0 + v * s, kQ0 * Eigen::Quaterniond(Eigen::AngleAxisd(s, axis))), t);
  }
  const Eigen::Matrix4d at_limit = filter.predict(t + 50'000);
  EXPECT_TRUE(filter.predict(t + 200'000) == at_limit);
  EXPECT_TRUE(filter.predict(t + 10'000'000) == at_limit);
  // The limit is where extrapolation stops, not a point before it.
  EXPECT_NEAR((translation(at_limit) - translation(filtered)).norm(), 100.0 * 0.050, 1e-6);
  EXPECT_NEAR(rotation_error(filtered, at_limit).norm(), 1.0 * 0.050, 1e-9);
  EXPECT_NEAR((translation(filter.predict(t + 20'000)) - translation(filtered)).norm(),
              100.0 * 0.020, 1e-6);
  // Never backwards: a time before the last update gives the filtered pose.
  EXPECT_TRUE(filter.predict(t) == filtered);
  EXPECT_TRUE(filter.predict(t - 20'000) == filtered);

  PoseFilterOptions o;
  o.max_prediction_ms = 0.0;
  PoseFilter no_prediction(o);
  no_prediction.update(pose(kP0, kQ0), 0);
  const Eigen::Matrix4d last =
      no_prediction.update(pose(kP0 + Eigen::Vector3d(3, 0, 0), kQ0), kFrameUs);
  EXPECT_TRUE(no_prediction.predict(kFrameUs + 30'000) == last);
}

// --- restarts -------------------------------------------------------------------------

TEST(PoseFilter, RestartsAfterAGapLongerThanResetAfter) {
  const Eigen::Matrix4d a = pose(kP0, kQ0);
  const Eigen::Matrix4d b =
      pose(kP0 + Eigen::Vector3d(3, -1, 0.5),
           kQ0 * Eigen::Quaterniond(Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitX())));
  for (const int64_t gap_us : {200'000, 300'000}) {
    PoseFilter filter;  // reset_after_ms = 250
    int64_t t = 0;
    for (int i = 0; i < 30; ++i) filter.update(a, t = i * kFrameUs);
    const Eigen::Matrix4d first = filter.update(b, t + gap_us);
    if (gap_us > 250'000) {
      EXPECT_TRUE(near(first, b)) << "gap " << gap_us << "\n" << first << "\n" << b;
      EXPECT_EQ(filter.linear_speed_mm_s(), 0.0);
      EXPECT_EQ(filter.angular_speed_rad_s(), 0.0);
      EXPECT_TRUE(filter.predict(t + gap_us + 30'000) == first);
    } else {
      // Within the gap: smoothed, so not all the way to b yet.
      EXPECT_GT((translation(first) - translation(b)).norm(), 0.1) << "gap " << gap_us;
      EXPECT_GT(rotation_error_deg(first, b), 0.1) << "gap " << gap_us;
    }
  }
}

TEST(PoseFilter, RestartsOnANonIncreasingTime) {
  const Eigen::Matrix4d a = pose(kP0, kQ0);
  const Eigen::Matrix4d b = pose(kP0 + Eigen::Vector3d(5, 0, 0), kQ0);
  PoseFilter filter;
  filter.update(a, 1'000'000);
  filter.update(a, 1'000'000 + kFrameUs);
  EXPECT_TRUE(near(filter.update(b, 1'000'000 + kFrameUs), b));
  filter.update(a, 1'000'000 + 2 * kFrameUs);
  EXPECT_TRUE(near(filter.update(b, 1'000'000), b));
}

TEST(PoseFilter, ResetForgetsThePose) {
  PoseFilter filter;
  EXPECT_FALSE(filter.has_pose());
  EXPECT_THROW(filter.predict(0), Error);
  filter.update(pose(kP0, kQ0), 0);
  EXPECT_TRUE(filter.has_pose());
  filter.update(pose(kP0 + Eigen::Vector3d(1, 0, 0), kQ0), kFrameUs);
  EXPECT_GT(filter.linear_speed_mm_s(), 0.0);
  filter.reset();
  EXPECT_FALSE(filter.has_pose());
  EXPECT_EQ(filter.linear_speed_mm_s(), 0.0);
  EXPECT_THROW(filter.predict(kFrameUs), Error);
  const Eigen::Matrix4d c = pose(kP0 + Eigen::Vector3d(9, 9, 9), kQ0);
  EXPECT_TRUE(near(filter.update(c, 2 * kFrameUs), c));
}

// --- disabled, options, invariants ----------------------------------------------------

TEST(PoseFilter, DisabledReturnsTheMeasurementsExactly) {
  PoseFilterOptions o;
  o.enabled = false;
  PoseFilter filter(o);
  Noise noise(3);
  for (int i = 0; i < 20; ++i) {
    // Deliberately not quite orthonormal: passed through untouched all the same.
    Eigen::Matrix4d m = noise.apply(pose(kP0 + Eigen::Vector3d(i * 3.0, 0, 0), kQ0), 1.0, 0.1);
    m(0, 1) += 1e-7;
    const int64_t t = i * kFrameUs;
    EXPECT_TRUE(filter.update(m, t) == m);
    EXPECT_TRUE(filter.predict(t + 40'000) == m);
    EXPECT_TRUE(filter.predict(t + 1'000'000) == m);
    EXPECT_EQ(filter.linear_speed_mm_s(), 0.0);
  }
}

TEST(PoseFilter, OutputRotationsStayOrthonormal) {
  PoseFilter filter;
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Quaterniond q = kQ0;
  Eigen::Vector3d p = kP0;
  for (int i = 0; i < 3000; ++i) {
    // A random walk with large steps (up to tens of degrees a frame) and an input matrix
    // that is orthonormal only to 1e-6, as a pose from elsewhere might be.
    const Eigen::Vector3d r(0.2 * n(rng), 0.2 * n(rng), 0.2 * n(rng));
    q = (q * Eigen::Quaterniond(Eigen::AngleAxisd(r.norm(), r.normalized()))).normalized();
    p += Eigen::Vector3d(n(rng), n(rng), n(rng)) * 5.0;
    Eigen::Matrix4d m = pose(p, q);
    m.topLeftCorner<3, 3>() *= 1.0 + 1e-6 * n(rng);
    const int64_t t = i * kFrameUs;
    expect_rigid(filter.update(m, t));
    expect_rigid(filter.predict(t + 45'000));
    if (HasFailure()) {
      ADD_FAILURE() << "frame " << i;
      return;
    }
  }
}

TEST(PoseFilter, UpdateAndPredictDoNotAllocate) {
  PoseFilter filter;
  Noise noise(4);
  std::vector<Eigen::Matrix4d> inputs(100);
  for (Eigen::Matrix4d& m : inputs) m = noise.apply(pose(kP0, kQ0), kSigmaMm, kSigmaRad);
  const long before = g_allocations.load();
  Eigen::Matrix4d sink = Eigen::Matrix4d::Zero();
  for (int i = 0; i < 100; ++i) {
    sink += filter.update(inputs[i], i * kFrameUs);
    sink += filter.predict(i * kFrameUs + 40'000);
  }
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_TRUE(sink.allFinite());
}

void expect_option_rejected(const std::string& name, void (*set)(PoseFilterOptions&)) {
  PoseFilterOptions o;
  set(o);
  try {
    const PoseFilter filter(o);
    ADD_FAILURE() << name << ": no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
  }
}

TEST(PoseFilter, RejectsBadOptionsByName) {
  expect_option_rejected("min_cutoff_hz", [](PoseFilterOptions& o) { o.min_cutoff_hz = -1.0; });
  expect_option_rejected("min_cutoff_hz", [](PoseFilterOptions& o) { o.min_cutoff_hz = 0.0; });
  expect_option_rejected("min_cutoff_hz", [](PoseFilterOptions& o) { o.min_cutoff_hz = NAN; });
  expect_option_rejected("beta_translation",
                         [](PoseFilterOptions& o) { o.beta_translation = -0.1; });
  expect_option_rejected("beta_rotation", [](PoseFilterOptions& o) { o.beta_rotation = INFINITY; });
  expect_option_rejected("d_cutoff_hz", [](PoseFilterOptions& o) { o.d_cutoff_hz = 0.0; });
  expect_option_rejected("max_prediction_ms",
                         [](PoseFilterOptions& o) { o.max_prediction_ms = -5.0; });
  expect_option_rejected("reset_after_ms", [](PoseFilterOptions& o) { o.reset_after_ms = 0.0; });
  // Zero betas (a fixed low-pass) and no prediction are legitimate.
  PoseFilterOptions ok;
  ok.beta_translation = 0.0;
  ok.beta_rotation = 0.0;
  ok.max_prediction_ms = 0.0;
  EXPECT_NO_THROW(PoseFilter{ok});
}

TEST(PoseFilter, RejectsANonFiniteMeasurementAndKeepsItsState) {
  PoseFilter filter;
  const Eigen::Matrix4d a = pose(kP0, kQ0);
  filter.update(a, 0);
  const Eigen::Matrix4d before = filter.update(a, kFrameUs);
  Eigen::Matrix4d bad = a;
  bad(1, 3) = NAN;
  EXPECT_THROW(filter.update(bad, 2 * kFrameUs), Error);
  EXPECT_TRUE(filter.predict(kFrameUs) == before);
  EXPECT_TRUE(filter.update(a, 2 * kFrameUs).allFinite());
}

// --- near 180° ------------------------------------------------------------------------

// At a half turn Eigen's matrix → quaternion conversion picks the sign by the largest
// diagonal element, so noise makes the measured quaternion's sign flip between frames;
// the filter must not average q and -q into nonsense.
TEST(PoseFilter, StaticPoseAtAHalfTurnIsSmoothedWithoutJumps) {
  const Eigen::Quaterniond half_turn(
      Eigen::AngleAxisd(kPi, Eigen::Vector3d(1, -1, 0).normalized()));
  const Jitter j = static_jitter({}, half_turn, 9);
  EXPECT_LT(j.filtered_deg, 0.40 * j.raw_deg);
  EXPECT_NEAR(j.raw_deg, std::sqrt(3.0) * 0.1, 0.01);

  // The input does flip: some measured quaternions are in opposite hemispheres.
  PoseFilter filter;
  Noise noise(10);
  const Eigen::Matrix4d truth = pose(kP0, half_turn);
  int flips = 0;
  Eigen::Quaterniond previous = Eigen::Quaterniond::Identity();
  double worst_deg = 0.0;
  for (int i = 0; i < 300; ++i) {
    const Eigen::Matrix4d m = noise.apply(truth, kSigmaMm, kSigmaRad);
    const Eigen::Quaterniond qm(Eigen::Matrix3d(m.topLeftCorner<3, 3>()));
    if (i > 0 && qm.dot(previous) < 0) ++flips;
    previous = qm;
    const Eigen::Matrix4d filtered = filter.update(m, i * kFrameUs);
    worst_deg = std::max(worst_deg, rotation_error_deg(truth, filtered));
  }
  EXPECT_GT(flips, 10);
  // Raw noise is 0.17° (3-D) with excursions to ~0.6°; the filtered pose stays closer.
  EXPECT_LT(worst_deg, 0.4);
}

TEST(PoseFilter, RotatingThroughAHalfTurnHasNoJump) {
  PoseFilter filter;
  const Eigen::Vector3d axis = Eigen::Vector3d(0.0, 0.0, 1.0);
  const double rate = 60.0 * kDeg;
  const auto truth_at = [&](int64_t t) {
    return pose(kP0, Eigen::Quaterniond(Eigen::AngleAxisd(rate * t * 1e-6, axis)));
  };
  const double expected = theoretical_lag(rate, 1.0, filter.options().beta_rotation) / kDeg;
  Eigen::Matrix4d previous = Eigen::Matrix4d::Identity();
  Eigen::Quaterniond previous_q = Eigen::Quaterniond::Identity();
  int flips = 0;
  for (int i = 0; i < 240; ++i) {  // 8 s, 480°
    const int64_t t = i * kFrameUs;
    const Eigen::Matrix4d m = truth_at(t);
    const Eigen::Quaterniond qm(Eigen::Matrix3d(m.topLeftCorner<3, 3>()));
    if (qm.dot(previous_q) < 0) ++flips;
    previous_q = qm;
    const Eigen::Matrix4d filtered = filter.update(m, t);
    if (i >= 30) {
      EXPECT_NEAR(rotation_error_deg(truth_at(t), filtered), expected, 0.01 * expected) << i;
      // One frame of motion: 60°/s · 33.3 ms = 2°.
      EXPECT_NEAR(rotation_error_deg(previous, filtered), 60.0 * kFrameUs * 1e-6, 0.01) << i;
      const Eigen::Matrix4d predicted = filter.predict(t + 40'000);
      EXPECT_NEAR(rotation_error_deg(truth_at(t + 40'000), predicted), expected, 0.01 * expected)
          << i;
    }
    previous = filtered;
  }
  // The run passes the half turn at 3 s, and the converted quaternion does flip
  // hemisphere on the way: at 240°, where the trace of the matrix turns positive and
  // Eigen switches from its largest-diagonal branch to the one that makes w ≥ 0.
  EXPECT_GE(flips, 1);
}

}  // namespace
}  // namespace ostd::tracking
