# The render quality needs neither devices nor GL: built from its sources alone.
add_executable(test_render_quality test_render_quality.cpp ${OSTD_SOURCE_DIR}/daemon/runtime/render_quality.cpp)
target_link_libraries(test_render_quality PRIVATE GTest::gtest_main)
gtest_discover_tests(test_render_quality TEST_PREFIX "runtime." DISCOVERY_TIMEOUT 30)

# The daemon's session recording: folders, names, room, and the log when it cannot record.
add_executable(test_session_recording test_session_recording.cpp)
target_link_libraries(test_session_recording PRIVATE ostd_runtime ostd_sessions GTest::gtest_main)
gtest_discover_tests(test_session_recording TEST_PREFIX "runtime." DISCOVERY_TIMEOUT 30)

# The frame loop's records of the jaw and the handpiece, and `ostd calibrate tool`, on the
# simulated camera with the offscreen display.
add_executable(test_tool_frames test_tool_frames.cpp)
target_link_libraries(test_tool_frames PRIVATE ostd_commands ostd_runtime GTest::gtest_main)
target_compile_definitions(test_tool_frames PRIVATE OSTD_SOURCE_DIR="${OSTD_SOURCE_DIR}")
gtest_discover_tests(test_tool_frames TEST_PREFIX "runtime." DISCOVERY_TIMEOUT 30
  PROPERTIES TIMEOUT 300)

# Every picture of the frame loop drawn again by the replay from its record: the guidance
# view, and the camera down inside the nerve's margin.
add_executable(test_replay_frames test_replay_frames.cpp)
target_link_libraries(test_replay_frames PRIVATE ostd_runtime GTest::gtest_main)
target_compile_definitions(test_replay_frames PRIVATE OSTD_SOURCE_DIR="${OSTD_SOURCE_DIR}")
gtest_discover_tests(test_replay_frames TEST_PREFIX "runtime." DISCOVERY_TIMEOUT 30
  PROPERTIES TIMEOUT 300)
