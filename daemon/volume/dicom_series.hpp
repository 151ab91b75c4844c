#pragma once
// A DICOM series (CT, CBCT, MR) as a volume, through GDCM: the files of a folder grouped by
// series, the slices sorted by their position along the slice normal, the spacing between
// them taken from those positions (SliceThickness is the slab, not the step), the
// orientation from ImageOrientationPatient, and the stored values rescaled by
// RescaleSlope/Intercept (to Hounsfield units for CT). GDCM decodes the compressed
// transfer syntaxes it was built with (JPEG, JPEG-LS, JPEG 2000, RLE).
//
// Refused, with a message naming the file: a folder with several series (unless one is
// chosen), missing or duplicated slices, uneven spacing, a tilted gantry (slices not
// stacked along their normal), slices of different size or orientation, files GDCM cannot
// read (truncated, not DICOM) and volumes larger than the limit.
#include <filesystem>
#include <string>
#include <vector>

#include "daemon/volume/volume.hpp"

namespace ostd::volume {

struct SeriesInfo {
  std::string uid;
  std::string description;
  std::string modality;
  int slices = 0;
};

// The series in `folder` (its regular files; files that are not DICOM are skipped).
// Throws ostd::Error naming the folder when it cannot be listed.
std::vector<SeriesInfo> list_dicom_series(const std::filesystem::path& folder);

// Reads the series `series_uid` of `folder`, or its only series when `series_uid` is
// empty. Throws ostd::Error naming the folder or the file and what is wrong.
Volume read_dicom_series(const std::filesystem::path& folder, const std::string& series_uid = "",
                         const ReadLimits& limits = {});

}  // namespace ostd::volume
