# The paper's equations reproduced on constructed ground truth. OpenCV is linked only to
# cross-check the distortion model against cv::projectPoints; ostd_model itself has none.
add_executable(test_model
  test_camera.cpp
  test_eye_calibration.cpp
  test_display_projection.cpp
)
target_link_libraries(test_model PRIVATE ostd_model ostd_opencv GTest::gtest_main)
# The prefix lets `ctest -R model` select exactly these tests.
gtest_discover_tests(test_model TEST_PREFIX "model.")

# Eq. 6–8 over many view pairs: the robust eye←camera solver and scale factor. OpenCV
# only makes the test data (poses solved from noisy corners, as the tracker does).
add_executable(test_eye_camera_solver test_eye_camera_solver.cpp)
target_link_libraries(test_eye_camera_solver PRIVATE ostd_model ostd_opencv GTest::gtest_main)
gtest_discover_tests(test_eye_camera_solver TEST_PREFIX "model.")

# SPAAM for a human eye: normalised DLT, refinement, decomposition, degenerate sets.
add_executable(test_spaam_solver test_spaam_solver.cpp)
target_link_libraries(test_spaam_solver PRIVATE ostd_model GTest::gmock GTest::gtest_main)
gtest_discover_tests(test_spaam_solver TEST_PREFIX "model.")

# The pivot calibration of the handpiece on poses made with Eigen alone.
add_executable(test_pivot_solver test_pivot_solver.cpp)
target_link_libraries(test_pivot_solver PRIVATE ostd_model GTest::gmock GTest::gtest_main)
gtest_discover_tests(test_pivot_solver TEST_PREFIX "model.")
