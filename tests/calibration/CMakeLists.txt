add_executable(test_calibration_file test_calibration_file.cpp)
target_link_libraries(test_calibration_file PRIVATE ostd_calibration GTest::gmock GTest::gtest_main)
# The shipped calibration is read from the source tree, where it lives.
target_compile_definitions(test_calibration_file PRIVATE OSTD_SOURCE_DIR="${OSTD_SOURCE_DIR}")
# The prefix lets `ctest -R calibration` select exactly these tests.
gtest_discover_tests(test_calibration_file TEST_PREFIX "calibration.")
