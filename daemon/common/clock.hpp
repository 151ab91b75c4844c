#pragma once
// All stage timings and frame timestamps are CLOCK_MONOTONIC microseconds: the same
// clock V4L2 stamps buffers with when it sets V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC, so a
// capture timestamp can be compared with the moment of presentation.
#include <cstdint>
#include <ctime>

namespace ostd {

inline int64_t monotonic_us() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
}

}  // namespace ostd
