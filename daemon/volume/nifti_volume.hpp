#pragma once
// A NIfTI-1 volume (.nii or .nii.gz) through niftilib: the grid placed by its sform when it
// has one, else its qform, else its voxel size alone; values scaled by scl_slope and
// scl_inter. NIfTI's world coordinates are RAS; they are turned into the LPS of DICOM
// (x and y negated), so that a NIfTI and a DICOM volume of the same scan coincide.
#include <filesystem>

#include "daemon/volume/volume.hpp"

namespace ostd::volume {

// Throws ostd::Error naming the file: not NIfTI-1, 4-D or more, a data type a scan is not
// stored in, data shorter than the header says (truncated), or larger than the limit.
Volume read_nifti(const std::filesystem::path& file, const ReadLimits& limits = {});

}  // namespace ostd::volume
