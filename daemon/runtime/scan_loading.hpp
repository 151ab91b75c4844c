#pragma once
// The case's scan ([volume] of the case file) made ready for the renderer, once, at load:
// read (a DICOM series or a NIfTI file), placed in the case frame (by its placement or by
// fitting its fiducials), cut to the region of interest and reduced to what the GPU's 3-D
// texture holds. Nothing of it happens per frame.
#include <string>

#include "daemon/config/case.hpp"
#include "overlay/renderer.hpp"

namespace ostd::runtime {

struct LoadedScan {
  overlay::SceneVolume volume;
  // One line for the journal: what was read, how it was placed, what is drawn and its
  // cost on the GPU, e.g. "scan ct/ (CT, 200×180×120 voxels of 0.40 mm) placed by 4
  // fiducials (FRE 0.09 mm, predicted TRE 0.12 mm at the region's centre), drawn as
  // 100×90×60 voxels (1.0 MiB), transfer canal".
  std::string summary;
};

// Throws ostd::Error naming the scan's path and what is wrong with it (unreadable,
// fiducials that do not fit, a region of interest outside the scan, ...).
LoadedScan load_scan(const config::CaseVolume& volume);

}  // namespace ostd::runtime
