#pragma once
// `ostd bench soak`: the whole pipeline of `ostd run` on the simulated camera, as fast
// as it goes, with the process's resident memory sampled every K frames. A daemon that
// runs all day must not grow: after the warm-up (first-use allocations of OpenCV, the GL
// driver's shader cache, the allocator's arenas) its RSS should stay flat, and the slope
// of a line fitted to the later samples says by how much it does not.
#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

namespace ostd::commands {

struct SoakOptions {
  std::filesystem::path config;
  int frames = 3000;
  int every = 100;  // sample the RSS every K frames
};

struct SoakSample {
  uint64_t frame = 0;  // frames presented when the sample was taken
  uint64_t rss_bytes = 0;
  uint64_t peak_rss_bytes = 0;
};

struct SoakResult {
  std::string source;  // the frame source's description
  int frames = 0, every = 0;
  uint64_t warmup_frames = 0;  // the samples from this frame on are fitted
  std::vector<SoakSample> samples;
  uint64_t rss_before_loop_bytes = 0;   // everything loaded and opened, no frame yet
  uint64_t rss_after_warmup_bytes = 0;  // the first sample at or after warmup_frames
  uint64_t rss_after_warmup_frame = 0;
  uint64_t rss_end_bytes = 0;   // after the loop
  uint64_t peak_rss_bytes = 0;  // the highest VmHWM of all readings
  // Slope of the least-squares line through the samples after the warm-up, KiB per 1000
  // frames; nullopt with fewer than 2 such samples.
  std::optional<double> growth_kib_per_1000_frames;
  std::size_t fitted_samples = 0;
  uint64_t presented = 0, tracked = 0;
  double seconds = 0.0;
  double fps = 0.0;
};

// Loads `options.config` as `ostd run` does, forces the simulated looping camera and no
// pacing, and runs options.frames frames. Throws ostd::Error (naming the file) on a bad
// configuration, calibration or case, and when --every exceeds --frames.
SoakResult run_soak_benchmark(const SoakOptions& options);

void print_soak_report(std::ostream& out, const SoakResult& result);

// The least-squares slope of y over x; nullopt with fewer than 2 points or all x equal.
std::optional<double> least_squares_slope(const std::vector<double>& x,
                                          const std::vector<double>& y);

}  // namespace ostd::commands
