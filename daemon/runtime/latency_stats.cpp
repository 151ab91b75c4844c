#include "daemon/runtime/latency_stats.hpp"

#include <algorithm>
#include <cmath>

namespace ostd::runtime {

int64_t Samples::percentile(double q) {
  if (values_.empty()) return 0;
  std::sort(values_.begin(), values_.end());
  const auto n = static_cast<double>(values_.size());
  const auto rank = static_cast<std::size_t>(std::max(1.0, std::ceil(q * n)));
  return values_[std::min(rank, values_.size()) - 1];
}

}  // namespace ostd::runtime
