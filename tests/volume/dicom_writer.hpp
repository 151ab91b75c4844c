#pragma once
// Writes CT slices as DICOM files through GDCM, for the tests and the example CT: the
// geometry and values are the caller's, so a test knows exactly what a reader must find.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace ostd::test {

struct CtSlice {
  std::string series_uid;
  std::string sop_uid;  // empty: a new one
  int cols = 0, rows = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // ImagePositionPatient, mm
  Eigen::Vector3d row_dir = Eigen::Vector3d::UnitX();
  Eigen::Vector3d col_dir = Eigen::Vector3d::UnitY();
  double spacing_x = 1, spacing_y = 1, thickness = 1;
  double slope = 1, intercept = -1024;
  std::vector<int16_t> stored;  // cols × rows stored values, row by row
  std::string description = "ostd test series";
};

// A new DICOM UID under GDCM's root.
std::string new_uid();
// Throws std::runtime_error when GDCM cannot write it.
void write_ct_slice(const std::filesystem::path& file, const CtSlice& slice);

}  // namespace ostd::test
