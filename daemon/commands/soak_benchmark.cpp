#include "daemon/commands/soak_benchmark.hpp"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <iostream>
#include <memory>
#include <ostream>

#include "daemon/common/error.hpp"
#include "daemon/common/process_memory.hpp"
#include "daemon/runtime/daemon_pipeline.hpp"
#include "daemon/runtime/session.hpp"

namespace ostd::commands {
namespace {

double kib(uint64_t bytes) {
  return static_cast<double>(bytes) / 1024.0;
}

double mib(uint64_t bytes) {
  return static_cast<double>(bytes) / (1024.0 * 1024.0);
}

}  // namespace

std::optional<double> least_squares_slope(const std::vector<double>& x,
                                          const std::vector<double>& y) {
  const std::size_t n = x.size() < y.size() ? x.size() : y.size();
  if (n < 2) return std::nullopt;
  double mean_x = 0.0, mean_y = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    mean_x += x[i];
    mean_y += y[i];
  }
  mean_x /= static_cast<double>(n);
  mean_y /= static_cast<double>(n);
  // Centred sums: RSS values are around 1e8 bytes, and the uncentred form would lose the
  // slope of a few KiB in the cancellation.
  double sxy = 0.0, sxx = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    sxy += (x[i] - mean_x) * (y[i] - mean_y);
    sxx += (x[i] - mean_x) * (x[i] - mean_x);
  }
  if (sxx == 0.0) return std::nullopt;
  return sxy / sxx;
}

SoakResult run_soak_benchmark(const SoakOptions& options) {
  if (options.frames < 1) throw Error("--frames must be at least 1");
  if (options.every < 1 || options.every > options.frames) {
    throw Error("--every " + std::to_string(options.every) + " must be from 1 to --frames (" +
                std::to_string(options.frames) + ")");
  }

  runtime::Session session = runtime::load_session(options.config);
  config::Config& cfg = session.config;
  // The simulated camera looping its sweep, so that any number of frames can be had on
  // any machine, and unpaced: the soak is about many frames, not about real time.
  cfg.camera.source = "sim:";
  cfg.camera.loop = true;
  cfg.run.frames = options.frames;

  // The objects of `ostd run` itself, so that what is measured is the daemon's memory.
  runtime::DaemonPipeline p(session, std::cerr);

  SoakResult result;
  result.source = p.source->describe();
  result.frames = options.frames;
  result.every = options.every;
  result.warmup_frames = static_cast<uint64_t>(options.frames / 10);
  // Reserved in full before the loop: the callback must not allocate, or the benchmark
  // would measure its own vector growing.
  result.samples.reserve(static_cast<std::size_t>(options.frames / options.every));

  runtime::LoopOptions loop = runtime::loop_options(cfg, p, &std::cerr);
  loop.pace_fps = 0.0;
  const auto every = static_cast<uint64_t>(options.every);
  std::vector<SoakSample>& samples = result.samples;
  loop.after_frame = [&samples, every](const runtime::LoopSummary& s) {
    if (s.frames % every != 0 || samples.size() == samples.capacity()) return;
    const ProcessMemory m = read_process_memory();
    samples.push_back({s.frames, m.rss_bytes, m.peak_rss_bytes});
  };

  result.rss_before_loop_bytes = read_process_memory().rss_bytes;
  const std::atomic<bool> stop{false};
  const runtime::LoopSummary summary = runtime::run_frame_loop(
      *p.source, p.tracker, session.calibration, *p.display, p.renderer, loop, stop);
  const ProcessMemory end = read_process_memory();

  result.rss_end_bytes = end.rss_bytes;
  // The highest of all readings, as the kernel's mark alone can sink by a few pages.
  result.peak_rss_bytes = end.peak_rss_bytes;
  for (const SoakSample& s : result.samples) {
    result.peak_rss_bytes = std::max(result.peak_rss_bytes, s.peak_rss_bytes);
  }
  result.presented = summary.frames;
  result.tracked = summary.tracked;
  result.seconds = summary.seconds;
  result.fps = summary.seconds > 0.0 ? static_cast<double>(summary.frames) / summary.seconds : 0.0;

  std::vector<double> x, y;
  for (const SoakSample& s : result.samples) {
    if (s.frame < result.warmup_frames) continue;
    if (x.empty()) {
      result.rss_after_warmup_bytes = s.rss_bytes;
      result.rss_after_warmup_frame = s.frame;
    }
    x.push_back(static_cast<double>(s.frame));
    y.push_back(static_cast<double>(s.rss_bytes));
  }
  result.fitted_samples = x.size();
  if (const std::optional<double> slope = least_squares_slope(x, y)) {
    result.growth_kib_per_1000_frames = *slope * 1000.0 / 1024.0;
  }
  return result;
}

void print_soak_report(std::ostream& out, const SoakResult& r) {
  char line[200];
  out << "ostd bench soak: " << r.frames << " frames of " << r.source
      << ", unpaced, the pipeline of ostd run; RSS sampled every " << r.every << " frames, warm-up "
      << r.warmup_frames << " frames\n";
  std::snprintf(line, sizeof line, "%8s %12s %12s\n", "frame", "rss KiB", "peak KiB");
  out << line;
  for (const SoakSample& s : r.samples) {
    std::snprintf(line, sizeof line, "%8llu %12.0f %12.0f\n",
                  static_cast<unsigned long long>(s.frame), kib(s.rss_bytes),
                  kib(s.peak_rss_bytes));
    out << line;
  }
  const auto figure = [&](const char* name, uint64_t bytes, const std::string& note) {
    std::snprintf(line, sizeof line, "%-18s %10.0f KiB (%.1f MiB)%s\n", name, kib(bytes),
                  mib(bytes), note.c_str());
    out << line;
  };
  figure("peak RSS:", r.peak_rss_bytes, "");
  figure("RSS before loop:", r.rss_before_loop_bytes, "");
  figure("RSS after warm-up:", r.rss_after_warmup_bytes,
         " at frame " + std::to_string(r.rss_after_warmup_frame));
  figure("RSS at end:", r.rss_end_bytes, " at frame " + std::to_string(r.presented));
  if (r.growth_kib_per_1000_frames) {
    std::snprintf(line, sizeof line,
                  "%-18s %+10.1f KiB per 1000 frames (least-squares fit over %zu samples after "
                  "warm-up)\n",
                  "growth:", *r.growth_kib_per_1000_frames, r.fitted_samples);
  } else {
    std::snprintf(line, sizeof line, "%-18s %10s (fewer than 2 samples after warm-up)\n",
                  "growth:", "n/a");
  }
  out << line;
  std::snprintf(line, sizeof line, "%-18s %10.1f (%llu frames in %.1f s, marker tracked in %llu)\n",
                "frames per second:", r.fps, static_cast<unsigned long long>(r.presented),
                r.seconds, static_cast<unsigned long long>(r.tracked));
  out << line;
}

}  // namespace ostd::commands
