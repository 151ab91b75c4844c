// Per-stage cost of the frame loop on this machine: simulated capture, marker tracking
// and overlay rendering, each on its own. `make bench` prints the figures; no test
// depends on them.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "daemon/app/session.hpp"
#include "daemon/capture/frame_source.hpp"
#include "daemon/model/calibration.hpp"
#include "daemon/tracking/marker_tracker.hpp"
#include "overlay/display.hpp"
#include "overlay/renderer.hpp"

namespace {

using namespace ostd;

config::Config shipped_config() {
  return app::load_config(std::filesystem::path(OSTD_SOURCE_DIR) / "config/ostd.toml");
}

void BM_SimCapture640x480(benchmark::State& state) {
  config::Config cfg = shipped_config();
  cfg.camera.loop = true;
  auto source = capture::open_source("sim:", cfg.camera, cfg.sim, cfg.tracking);
  for (auto _ : state) benchmark::DoNotOptimize(source->next());
}
BENCHMARK(BM_SimCapture640x480)->Unit(benchmark::kMillisecond);

void BM_Track640x480(benchmark::State& state) {
  config::Config cfg = shipped_config();
  auto source = capture::open_source("sim:", cfg.camera, cfg.sim, cfg.tracking);
  const capture::Frame frame = *source->next();
  model::Intrinsics k;
  k.fx = cfg.sim.intrinsics[0];
  k.skew = cfg.sim.intrinsics[1];
  k.cx = cfg.sim.intrinsics[2];
  k.fy = cfg.sim.intrinsics[3];
  k.cy = cfg.sim.intrinsics[4];
  tracking::MarkerTracker tracker(cfg.tracking, k, model::Distortion{});
  for (auto _ : state) {
    const tracking::TrackResult r = tracker.track(frame.gray);
    if (!r.detected) state.SkipWithError("marker not found");
    benchmark::DoNotOptimize(r.T_cam_marker);
  }
}
BENCHMARK(BM_Track640x480)->Unit(benchmark::kMillisecond);

void BM_RenderExampleCase430x240(benchmark::State& state) {
  const app::Session session =
      app::load_session(std::filesystem::path(OSTD_SOURCE_DIR) / "config/ostd.toml");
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

}  // namespace

BENCHMARK_MAIN();
