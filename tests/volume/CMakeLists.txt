find_package(GDCM REQUIRED)
add_library(ostd_test_dicom_writer STATIC dicom_writer.cpp)
target_link_libraries(ostd_test_dicom_writer PUBLIC Eigen3::Eigen PRIVATE gdcmMSFF)

add_executable(test_volume test_dicom_series.cpp test_nifti_volume.cpp test_registration.cpp test_volume_ops.cpp)
target_link_libraries(test_volume
  PRIVATE GTest::gtest_main ostd_volume ostd_test_dicom_writer ostd_common)
gtest_discover_tests(test_volume TEST_PREFIX "volume." DISCOVERY_TIMEOUT 30)
