#pragma once
// Fitting a scan to the box: a CBCT of a head is 500³ voxels and more, the overlay needs
// the jaw's region of interest, and the box's GPU holds a 3-D texture of a few hundred
// voxels a side. Both steps run once, at load, never per frame.
#include <cstddef>

#include <Eigen/Core>

#include "daemon/volume/volume.hpp"

namespace ostd::volume {

// The voxels of `v` whose centres lie in the box [lo, hi] of patient coordinates (the
// case's region of interest, mapped into the scan), placed where they were. Throws
// ostd::Error when the box holds no voxel of the scan.
Volume crop_to_box(const Volume& v, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi);

// `v` reduced by averaging blocks of f_i × f_j × f_k voxels (whole factors, the smallest
// that fit) until no side exceeds max_side and there are at most max_voxels; each new
// voxel sits at the centre of its block. Unchanged when it fits already.
Volume reduce_to_fit(const Volume& v, int max_side, std::size_t max_voxels);

}  // namespace ostd::volume
