# Scanned volumes (CT, CBCT, MR): DICOM series through GDCM, NIfTI through niftilib.
find_package(GDCM REQUIRED)
add_library(ostd_volume dicom_series.cpp)
target_link_libraries(ostd_volume PUBLIC Eigen3::Eigen PRIVATE ostd_common gdcmMSFF)
