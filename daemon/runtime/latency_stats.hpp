#pragma once
// Per-interval statistics of the frame loop: how many frames, how many tracked, and the
// distribution of each stage's duration. Values are kept in buffers reserved once, so
// recording a frame never allocates in the steady state.
#include <cstdint>
#include <vector>

namespace ostd::runtime {

// A set of durations (microseconds) with percentiles.
class Samples {
 public:
  explicit Samples(std::size_t capacity = 4096) { values_.reserve(capacity); }
  void add(int64_t us) {
    if (values_.size() < values_.capacity()) values_.push_back(us);
  }
  void clear() { values_.clear(); }
  std::size_t size() const { return values_.size(); }
  // Nearest-rank percentile, q in [0, 1]; 0 when empty. Sorts in place.
  int64_t percentile(double q);

 private:
  std::vector<int64_t> values_;
};

struct Stages {
  Samples wait;     // waiting for the source to hand out a frame
  Samples detect;   // marker detection and corner refinement
  Samples pose;     // solvePnP
  Samples filter;   // pose filter and prediction
  Samples render;   // projection and GL drawing
  Samples present;  // handing the picture to the display
  Samples latency;  // capture timestamp → presented, the figure an OST display lives by
  void clear() {
    for (Samples* s : {&wait, &detect, &pose, &filter, &render, &present, &latency}) s->clear();
  }
};

}  // namespace ostd::runtime
