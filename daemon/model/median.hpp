#pragma once
// The median, shared by the solvers' robust statistics (MAD-based outlier rejection).
#include <algorithm>
#include <cstddef>
#include <vector>

namespace ostd::model {

// Of an even count, the mean of the two middle values; of none, undefined (callers have
// at least one value).
inline double median(std::vector<double> v) {
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
  const double upper = v[mid];
  if (v.size() % 2 == 1) return upper;
  const double lower = *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid));
  return 0.5 * (lower + upper);
}

}  // namespace ostd::model
