#pragma once
// A scanned volume (CT, CBCT, MR) as the overlay uses it: a regular grid of values with
// its placement in the scanner's patient coordinates. DICOM's patient coordinates are LPS
// (x to the patient's left, y to the back, z to the head), millimetres; NIfTI's are RAS
// and are turned into LPS on import, so that every volume means the same thing here.
#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace ostd::volume {

struct Volume {
  int nx = 0, ny = 0, nz = 0;  // voxels along i (fastest), j, k
  // Voxel centre (i, j, k) → patient coordinates (LPS, mm): p = T_patient_voxel (i, j, k, 1).
  // Its columns are the grid's axes scaled by the spacing.
  Eigen::Matrix4d T_patient_voxel = Eigen::Matrix4d::Identity();
  // i fastest, then j, then k. CT: Hounsfield units (stored values × slope + intercept);
  // other modalities: the values the file's rescale gives.
  std::vector<float> values;
  std::string modality;     // "CT", "MR", ... ("" when the file does not say)
  std::string description;  // series description, for the log
  std::string source;       // the folder or file it was read from

  std::size_t voxels() const {
    return static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny) *
           static_cast<std::size_t>(nz);
  }
  float at(int i, int j, int k) const {
    return values[(static_cast<std::size_t>(k) * static_cast<std::size_t>(ny) +
                   static_cast<std::size_t>(j)) *
                      static_cast<std::size_t>(nx) +
                  static_cast<std::size_t>(i)];
  }
  // The spacing along i, j and k, mm.
  Eigen::Vector3d spacing_mm() const;
};

// What a reader may take: the decoded volume's bytes (as floats), at most.
struct ReadLimits {
  std::size_t max_bytes = std::size_t{512} << 20;
  // Slices whose spacing differs from the series' median by more than this fraction are
  // refused as uneven (a missing slice is twice the spacing).
  double spacing_tolerance = 0.05;
};

}  // namespace ostd::volume
