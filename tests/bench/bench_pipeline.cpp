// Per-stage cost of the frame loop on this machine: simulated capture, marker tracking
// and overlay rendering, each on its own. `make bench` prints the figures; no test
// depends on them.
#include <benchmark/benchmark.h>

#include <array>
#include <filesystem>
#include <random>

#include "daemon/bench/sim_frames.hpp"
#include "daemon/capture/frame_source.hpp"
#include "daemon/model/calibration.hpp"
#include "daemon/runtime/session.hpp"
#include "daemon/tracking/marker_tracker.hpp"
#include "daemon/tracking/pose_filter.hpp"
#include "overlay/display.hpp"
#include "overlay/renderer.hpp"
#include "tests/bench/allocation_counter.hpp"

namespace {

using namespace ostd;

config::Config shipped_config() {
  return runtime::load_config(std::filesystem::path(OSTD_SOURCE_DIR) / "config/ostd.toml");
}

void BM_SimCapture640x480(benchmark::State& state) {
  config::Config cfg = shipped_config();
  cfg.camera.loop = true;
  auto source = capture::open_source("sim:", cfg.camera, cfg.sim, cfg.tracking);
  for (auto _ : state) benchmark::DoNotOptimize(source->next());
}
BENCHMARK(BM_SimCapture640x480)->Unit(benchmark::kMillisecond);

// Tracking one frame of the case on the shipped config's simulated camera: the daemon's
// options (search window around the last pose, half-size detection), or whole frames at
// full size; with the example case's one marker, or its four-marker board.
void track_benchmark(benchmark::State& state, bool daemon_options, const char* case_file) {
  config::Config cfg = shipped_config();
  const config::Case c = runtime::load_case(std::filesystem::path(OSTD_SOURCE_DIR) / case_file,
                                            cfg.tracking.dictionary);
  auto source = capture::open_source("sim:", cfg.camera, cfg.sim, cfg.tracking, c.markers);
  const capture::Frame frame = *source->next();
  tracking::TrackerOptions options;
  if (daemon_options) options = tracking::tracker_options(cfg.tracking);
  tracking::MarkerTracker tracker(cfg.tracking, bench::intrinsics_of(cfg.sim), model::Distortion{},
                                  options, c.markers);
  // The same frame again and again, 30 fps apart: the steady state of a still head.
  int64_t t_us = 0;
  for (int i = 0; i < 3; ++i) tracker.track(frame.gray, t_us += 33333);
  const uint64_t allocations_before = bench::allocations_so_far();
  for (auto _ : state) {
    const tracking::TrackResult r = tracker.track(frame.gray, t_us += 33333);
    if (!r.detected) state.SkipWithError("marker not found");
    benchmark::DoNotOptimize(r.T_cam_marker);
  }
  state.counters["allocs/frame"] =
      static_cast<double>(bench::allocations_so_far() - allocations_before) /
      static_cast<double>(state.iterations());
}
void BM_Track640x480(benchmark::State& state) {
  track_benchmark(state, true, "config/cases/example/case.toml");
}
void BM_Track640x480FullFrame(benchmark::State& state) {
  track_benchmark(state, false, "config/cases/example/case.toml");
}
void BM_TrackBoard640x480(benchmark::State& state) {
  track_benchmark(state, true, "config/cases/example/board.toml");
}
BENCHMARK(BM_Track640x480)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Track640x480FullFrame)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TrackBoard640x480)->Unit(benchmark::kMillisecond);

void BM_RenderExampleCase430x240(benchmark::State& state) {
  const runtime::Session session =
      runtime::load_session(std::filesystem::path(OSTD_SOURCE_DIR) / "config/ostd.toml");
  auto display = overlay::open_offscreen_display(session.calibration.display_width,
                                                 session.calibration.display_height);
  overlay::Renderer renderer(*display, session.scene);
  display->make_current();
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = Eigen::Vector3d(1, -1, -1).asDiagonal();
  T.topRightCorner<3, 1>() << 0, -100, 400;
  overlay::DrawParams params;
  params.state = overlay::TrackingState::kTracking;
  params.P_display_marker = model::display_projection(session.calibration, T);
  for (auto _ : state) {
    renderer.draw(params);
    benchmark::DoNotOptimize(display->present());
  }
}
BENCHMARK(BM_RenderExampleCase430x240)->Unit(benchmark::kMillisecond);

// One frame's filtering: update with the measured pose, then predict to display time.
// The poses are a static marker with tracker-like noise, made before timing starts.
void BM_PoseFilterUpdate(benchmark::State& state) {
  std::mt19937 rng(1);
  std::normal_distribution<double> n(0.0, 1.0);
  std::array<Eigen::Matrix4d, 256> poses;
  for (Eigen::Matrix4d& T : poses) {
    const Eigen::Vector3d r = 0.1 * M_PI / 180.0 * Eigen::Vector3d(n(rng), n(rng), n(rng));
    T = Eigen::Matrix4d::Identity();
    T.topLeftCorner<3, 3>() = Eigen::AngleAxisd(r.norm(), r.normalized()).toRotationMatrix();
    T.topRightCorner<3, 1>() =
        Eigen::Vector3d(0, -100, 400) + 0.05 * Eigen::Vector3d(n(rng), n(rng), n(rng));
  }
  tracking::PoseFilter filter;
  int64_t t_us = 0;
  std::size_t i = 0;
  const uint64_t allocations_before = bench::allocations_so_far();
  for (auto _ : state) {
    t_us += 33333;
    benchmark::DoNotOptimize(filter.update(poses[i], t_us));
    benchmark::DoNotOptimize(filter.predict(t_us + 40000));
    i = (i + 1) % poses.size();
  }
  state.counters["allocs/frame"] =
      static_cast<double>(bench::allocations_so_far() - allocations_before) /
      static_cast<double>(state.iterations());
}
BENCHMARK(BM_PoseFilterUpdate);

}  // namespace

BENCHMARK_MAIN();
