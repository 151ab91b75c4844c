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
