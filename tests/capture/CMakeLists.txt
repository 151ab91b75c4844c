add_executable(test_capture
  test_open_source.cpp
  test_sim.cpp
  test_file_sources.cpp
  test_v4l2.cpp
  test_reconnecting_source.cpp
  test_libcamera.cpp
)
target_link_libraries(test_capture PRIVATE ostd_capture PkgConfig::LIBCAMERA GTest::gtest_main)
# The prefix lets `ctest -R capture` select this module's tests.
gtest_discover_tests(test_capture TEST_PREFIX "capture.")
