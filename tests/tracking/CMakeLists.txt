add_executable(test_tracking test_tracking.cpp)
target_link_libraries(test_tracking
  PRIVATE GTest::gtest_main ostd_tracking ostd_capture ostd_config ostd_common)
gtest_discover_tests(test_tracking TEST_PREFIX "tracking." DISCOVERY_TIMEOUT 30)

add_executable(test_pose_filter test_pose_filter.cpp)
target_link_libraries(test_pose_filter PRIVATE GTest::gtest_main ostd_tracking ostd_common)
gtest_discover_tests(test_pose_filter TEST_PREFIX "tracking." DISCOVERY_TIMEOUT 30)

add_executable(test_independent_frames test_independent_frames.cpp)
target_link_libraries(test_independent_frames
  PRIVATE GTest::gtest_main ostd_bench ostd_tracking ostd_common)
gtest_discover_tests(test_independent_frames TEST_PREFIX "tracking." DISCOVERY_TIMEOUT 30)

add_executable(test_pose_check test_pose_check.cpp)
target_link_libraries(test_pose_check PRIVATE GTest::gtest_main ostd_bench ostd_tracking ostd_common)
gtest_discover_tests(test_pose_check TEST_PREFIX "tracking." DISCOVERY_TIMEOUT 30)

# The jaw and the handpiece tracked in the same frames, and the pivot calibration on the
# simulated camera's swinging handpiece.
add_executable(test_tool_tracking test_tool_tracking.cpp)
target_link_libraries(test_tool_tracking
  PRIVATE GTest::gtest_main ostd_tracking ostd_capture ostd_config ostd_model ostd_common)
target_compile_definitions(test_tool_tracking PRIVATE OSTD_SOURCE_DIR="${OSTD_SOURCE_DIR}")
gtest_discover_tests(test_tool_tracking TEST_PREFIX "tracking." DISCOVERY_TIMEOUT 30)


# The same on prints warped onto photographs, without ostd's simulator.
add_executable(test_tool_photographs test_tool_photographs.cpp)
target_link_libraries(test_tool_photographs
  PRIVATE GTest::gtest_main ostd_bench ostd_tracking ostd_model ostd_common)
gtest_discover_tests(test_tool_photographs TEST_PREFIX "tracking." DISCOVERY_TIMEOUT 30)
