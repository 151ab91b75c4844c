#include "daemon/volume/volume_ops.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include <Eigen/LU>

#include "daemon/common/error.hpp"

namespace ostd::volume {

Volume crop_to_box(const Volume& v, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  // The box's corners in voxel indices: the index box around them holds every voxel whose
  // centre may be inside; each is then tested exactly.
  const Eigen::Matrix4d T_voxel_patient = v.T_patient_voxel.inverse();
  Eigen::Vector3d first(1e300, 1e300, 1e300), last(-1e300, -1e300, -1e300);
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3d corner((c & 1) ? hi.x() : lo.x(), (c & 2) ? hi.y() : lo.y(),
                                 (c & 4) ? hi.z() : lo.z());
    const Eigen::Vector3d ijk = (T_voxel_patient * corner.homogeneous()).head<3>();
    first = first.cwiseMin(ijk);
    last = last.cwiseMax(ijk);
  }
  const std::array<int, 3> n = {v.nx, v.ny, v.nz};
  std::array<int, 3> from{}, to{};
  for (int a = 0; a < 3; ++a) {
    from[a] = std::max(0, static_cast<int>(std::ceil(first[a] - 1e-9)));
    to[a] = std::min(n[a] - 1, static_cast<int>(std::floor(last[a] + 1e-9)));
    if (from[a] > to[a]) {
      throw Error(v.source + ": the region of interest holds none of the scan's voxels");
    }
  }
  Volume out;
  out.nx = to[0] - from[0] + 1;
  out.ny = to[1] - from[1] + 1;
  out.nz = to[2] - from[2] + 1;
  out.T_patient_voxel = v.T_patient_voxel;
  out.T_patient_voxel.topRightCorner<3, 1>() =
      (v.T_patient_voxel * Eigen::Vector4d(from[0], from[1], from[2], 1)).head<3>();
  out.modality = v.modality;
  out.description = v.description;
  out.source = v.source;
  out.values.resize(out.voxels());
  std::size_t o = 0;
  for (int k = from[2]; k <= to[2]; ++k) {
    for (int j = from[1]; j <= to[1]; ++j) {
      for (int i = from[0]; i <= to[0]; ++i) out.values[o++] = v.at(i, j, k);
    }
  }
  return out;
}

Volume reduce_to_fit(const Volume& v, int max_side, std::size_t max_voxels) {
  std::array<int, 3> f = {1, 1, 1};
  const std::array<int, 3> n = {v.nx, v.ny, v.nz};
  const auto side = [&](int a) { return (n[a] + f[a] - 1) / f[a]; };
  const auto count = [&] {
    return static_cast<std::size_t>(side(0)) * static_cast<std::size_t>(side(1)) *
           static_cast<std::size_t>(side(2));
  };
  for (int a = 0; a < 3; ++a) {
    while (side(a) > max_side) ++f[a];
  }
  // Then the axis with the finest voxels (in mm) first, so the voxels stay near-cubic.
  const Eigen::Vector3d spacing = v.spacing_mm();
  while (count() > max_voxels) {
    int finest = 0;
    for (int a = 1; a < 3; ++a) {
      if (spacing[a] * f[a] < spacing[finest] * f[finest] && side(a) > 1) finest = a;
    }
    if (side(finest) == 1) break;
    ++f[finest];
  }
  if (f == std::array<int, 3>{1, 1, 1}) return v;
  Volume out;
  out.nx = side(0);
  out.ny = side(1);
  out.nz = side(2);
  out.modality = v.modality;
  out.description = v.description;
  out.source = v.source;
  // New voxel (i, j, k) is the block of old voxels f·(i, j, k) .. f·(i, j, k) + f − 1.
  Eigen::Matrix4d scale = Eigen::Matrix4d::Identity();
  for (int a = 0; a < 3; ++a) {
    scale(a, a) = f[a];
    scale(a, 3) = 0.5 * (f[a] - 1);
  }
  out.T_patient_voxel = v.T_patient_voxel * scale;
  out.values.assign(out.voxels(), 0.0f);
  for (int k = 0; k < out.nz; ++k) {
    for (int j = 0; j < out.ny; ++j) {
      for (int i = 0; i < out.nx; ++i) {
        double sum = 0;
        int used = 0;
        for (int c = k * f[2]; c < std::min(n[2], (k + 1) * f[2]); ++c) {
          for (int b = j * f[1]; b < std::min(n[1], (j + 1) * f[1]); ++b) {
            for (int a = i * f[0]; a < std::min(n[0], (i + 1) * f[0]); ++a) {
              sum += v.at(a, b, c);
              ++used;
            }
          }
        }
        out.values[(static_cast<std::size_t>(k) * out.ny + j) * out.nx + i] =
            static_cast<float>(sum / used);
      }
    }
  }
  return out;
}

}  // namespace ostd::volume
