// Per-stage cost of the frame loop on this machine: simulated capture, marker tracking
// and overlay rendering, each on its own. `make bench` prints the figures; no test
// depends on them.
#include <benchmark/benchmark.h>

#include <array>
#include <chrono>
#include <filesystem>
#include <memory>
#include <random>
#include <sstream>
#include <thread>

#include <unistd.h>

#include "daemon/bench/sim_frames.hpp"
#include "daemon/capture/frame_source.hpp"
#include "daemon/guidance/guidance.hpp"
#include "daemon/model/calibration.hpp"
#include "daemon/runtime/session.hpp"
#include "daemon/runtime/session_recording.hpp"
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

// The shipped session's case drawn on its display, the marker 400 mm in front of the
// camera (the XY table's start).
struct ExampleRendering {
  runtime::Session session =
      runtime::load_session(std::filesystem::path(OSTD_SOURCE_DIR) / "config/ostd.toml");
  std::unique_ptr<overlay::Display> display = overlay::open_offscreen_display(
      session.calibration.display_width, session.calibration.display_height);
  overlay::Renderer renderer{*display, session.scene};
  overlay::DrawParams params;

  ExampleRendering() {
    display->make_current();
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    T.topLeftCorner<3, 3>() = Eigen::Vector3d(1, -1, -1).asDiagonal();
    T.topRightCorner<3, 1>() << 0, -100, 400;
    params.state = overlay::TrackingState::kTracking;
    params.P_display_marker = model::display_projection(session.calibration, T);
  }
  void frame() {
    renderer.draw(params);
    benchmark::DoNotOptimize(display->present());
  }
};

void BM_RenderExampleCase430x240(benchmark::State& state) {
  ExampleRendering example;
  for (auto _ : state) example.frame();
}
BENCHMARK(BM_RenderExampleCase430x240)->Unit(benchmark::kMillisecond);

// The guidance's figures for one drill pose on the example case: the nerve distance
// through the BVH over the canal's 1056 triangles, and near the canal (inside its box)
// the winding number over all of them. The tips walk down the plan's axis from 5 mm above
// the entry to 1 mm past the apex and on into the canal, as a drilling does.
void BM_GuidanceFiguresExampleCanal(benchmark::State& state) {
  const runtime::Session session =
      runtime::load_session(std::filesystem::path(OSTD_SOURCE_DIR) / "config/ostd.toml");
  const config::CasePlan& plan = session.case_description.plan.value();
  const overlay::SceneObject* canal = nullptr;
  for (const auto& o : session.scene)
    if (o.name == plan.nerve_object) canal = &o;
  const guidance::NerveSurface nerve(canal->mesh.positions, canal->mesh.indices,
                                     canal->T_marker_object);
  const Eigen::Vector3d entry(plan.entry_mm[0], plan.entry_mm[1], plan.entry_mm[2]);
  std::vector<guidance::DrillPose> poses;
  for (double depth = -5; depth <= 14; depth += 0.1) {
    poses.push_back({entry - Eigen::Vector3d(0, 0, depth), -Eigen::Vector3d::UnitZ()});
  }
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(guidance::compute_figures(plan, nerve, poses[i]));
    i = (i + 1) % poses.size();
  }
  state.counters["triangles"] = static_cast<double>(nerve.triangle_count());
}
BENCHMARK(BM_GuidanceFiguresExampleCanal)->Unit(benchmark::kMicrosecond);

// The nerve distance on a canal as fine as a CBCT segmentation's: a tube of 64 sides and
// state.range(0) rings (128 triangles a ring), the tip 2 to 7 mm above it, outside its
// box: the BVH's cost alone (the winding number, which visits every triangle, is
// computed only inside the box).
void BM_NerveDistanceFineCanal(benchmark::State& state) {
  const auto rings = static_cast<int>(state.range(0));
  std::vector<Eigen::Vector3f> positions;
  std::vector<uint32_t> indices;
  for (int r = 0; r < rings; ++r) {
    for (int k = 0; k < 64; ++k) {
      const double phi = 2 * M_PI * k / 64;
      positions.emplace_back(static_cast<float>(0.1 * r), static_cast<float>(1.25 * std::cos(phi)),
                             static_cast<float>(1.25 * std::sin(phi)));
    }
  }
  for (uint32_t r = 0; r + 1 < static_cast<uint32_t>(rings); ++r) {
    for (uint32_t k = 0; k < 64; ++k) {
      const uint32_t a = r * 64 + k, b = r * 64 + (k + 1) % 64;
      indices.insert(indices.end(), {a, a + 64, b, b, a + 64, b + 64});
    }
  }
  const guidance::NerveSurface nerve(positions, indices);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> along(0, 0.1 * rings), side(3, 8);
  std::vector<Eigen::Vector3d> tips;
  tips.reserve(256);
  for (int k = 0; k < 256; ++k) tips.emplace_back(along(rng), 0, side(rng));  // above its box
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(nerve.nearest(tips[i]));
    i = (i + 1) % tips.size();
  }
  state.counters["triangles"] = static_cast<double>(nerve.triangle_count());
}
BENCHMARK(BM_NerveDistanceFineCanal)->Arg(100)->Arg(1000)->Unit(benchmark::kMicrosecond);

// The example case with the guidance view over it (the drill on the plan, 3 mm deep),
// against BM_RenderExampleCase430x240 without it: what the view adds to a frame.
void BM_RenderExampleCaseWithGuidance430x240(benchmark::State& state) {
  ExampleRendering example;
  const config::CasePlan& plan = example.session.case_description.plan.value();
  overlay::GuidanceView view;
  view.tip_mm = Eigen::Vector3d(plan.entry_mm[0], plan.entry_mm[1], plan.entry_mm[2] - 3);
  view.direction = -Eigen::Vector3d::UnitZ();
  view.depth_mm = 3;
  view.depth_remaining_mm = 7;
  int frame = 0;
  for (auto _ : state) {
    // A figure that changes every frame, as a drilling's do: its text is drawn again.
    view.nerve_distance_mm = 5.5 - 0.1 * (frame++ % 30);
    example.params.guidance = view;
    example.frame();
  }
}
BENCHMARK(BM_RenderExampleCaseWithGuidance430x240)->Unit(benchmark::kMillisecond);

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

// What recording a session costs the frame loop per frame: the frame's record queued,
// and every state.range(0)th frame a copy of the 640×480 camera picture handed to the
// writer's thread, which encodes and writes it meanwhile. Frames come at 30 fps, as from
// the camera (the time between them is not counted): 300 frames, 10 s, into a session
// file under /tmp. "writer kept up" is 1 when the recording did not stop (its queue never
// overflowed); "% of frame" is the cost against the 33.3 ms of a frame.
void BM_SessionRecordingFrame(benchmark::State& state) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("ostd-bench-sessions-" + std::to_string(getpid()));
  std::filesystem::remove_all(dir);
  config::SessionConfig config;
  config.dir = dir;
  config.picture_every = static_cast<int>(state.range(0));
  config.max_mb = 4000;
  config.keep_mb = 4000;
  std::ostringstream log;
  std::unique_ptr<runtime::SessionRecording> recording =
      runtime::SessionRecording::start(config, {{"case_name", "bench"}}, log);
  if (!recording) {
    state.SkipWithError(log.str().c_str());
    return;
  }
  const config::Config cfg = shipped_config();
  const capture::Frame picture =
      *capture::open_source("sim:", cfg.camera, cfg.sim, cfg.tracking)->next();
  sessions::FrameSample sample;
  sample.jaw.state = sessions::BodyState::kTracking;
  sample.jaw.T_cam_body = Eigen::Matrix4d::Identity();
  sample.T_cam_case_drawn = Eigen::Matrix4d::Identity();
  sample.tool.state = sessions::BodyState::kTracking;
  sample.tool.T_cam_body = Eigen::Matrix4d::Identity();
  sample.tip_case_mm = Eigen::Vector3d(17, -45, 20);
  sample.axis_case = -Eigen::Vector3d::UnitZ();
  sample.guidance = sessions::GuidanceSample{0.5, 4.0, 3.0, 2.5, false};
  int64_t t_us = 0;
  double spent_s = 0;
  auto next = std::chrono::steady_clock::now();
  for (auto _ : state) {
    t_us += 33333;
    sample.t_capture_us = t_us;
    sample.t_present_us = t_us + 8000;
    const auto start = std::chrono::steady_clock::now();
    recording->frame(sample, picture.gray);
    const double s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    state.SetIterationTime(s);
    spent_s += s;
    next += std::chrono::microseconds(33333);
    std::this_thread::sleep_until(next);
  }
  state.counters["writer kept up"] = recording->problem().empty() ? 1 : 0;
  state.counters["% of frame"] =
      100.0 * spent_s / static_cast<double>(state.iterations()) / 0.033333;
  recording.reset();  // the writer's last batch and the end time
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_SessionRecordingFrame)
    ->Arg(30)
    ->Arg(1)
    ->Iterations(300)
    ->UseManualTime()
    ->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
