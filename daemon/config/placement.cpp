#include "daemon/config/placement.hpp"

#include <cmath>
#include <numbers>

namespace ostd::config {

std::array<double, 16> marker_from_object(const std::array<double, 3>& position_mm,
                                          const std::array<double, 3>& rotation_deg) {
  constexpr double kRadiansPerDegree = std::numbers::pi / 180.0;
  const double cx = std::cos(rotation_deg[0] * kRadiansPerDegree);
  const double sx = std::sin(rotation_deg[0] * kRadiansPerDegree);
  const double cy = std::cos(rotation_deg[1] * kRadiansPerDegree);
  const double sy = std::sin(rotation_deg[1] * kRadiansPerDegree);
  const double cz = std::cos(rotation_deg[2] * kRadiansPerDegree);
  const double sz = std::sin(rotation_deg[2] * kRadiansPerDegree);
  // R = Rz · Ry · Rx, multiplied out.
  return {cz * cy,
          cz * sy * sx - sz * cx,
          cz * sy * cx + sz * sx,
          position_mm[0],
          sz * cy,
          sz * sy * sx + cz * cx,
          sz * sy * cx - cz * sx,
          position_mm[1],
          -sy,
          cy * sx,
          cy * cx,
          position_mm[2],
          0,
          0,
          0,
          1};
}

}  // namespace ostd::config
