add_executable(test_calibration_file test_calibration_file.cpp)
target_link_libraries(test_calibration_file PRIVATE ostd_calibration GTest::gmock GTest::gtest_main)
# The shipped calibration is read from the source tree, where it lives.
target_compile_definitions(test_calibration_file PRIVATE OSTD_SOURCE_DIR="${OSTD_SOURCE_DIR}")
# The prefix lets `ctest -R calibration` select exactly these tests.
gtest_discover_tests(test_calibration_file TEST_PREFIX "calibration.")

# Camera intrinsics (`ostd calibrate camera`) on rendered board views with a known truth,
# and the command itself, which lives in ostd_commands.
add_executable(test_camera_calibration test_camera_calibration.cpp board_views.cpp)
target_link_libraries(test_camera_calibration PRIVATE ostd_commands ostd_calibration ostd_capture
                      ostd_opencv CLI11::CLI11 GTest::gmock GTest::gtest_main)
target_compile_definitions(test_camera_calibration PRIVATE OSTD_SOURCE_DIR="${OSTD_SOURCE_DIR}")
gtest_discover_tests(test_camera_calibration TEST_PREFIX "calibration." DISCOVERY_TIMEOUT 30)

# The calibration store: commit, list, show, rollback, keeping the last N, refusing bad
# files, and a writer killed at random moments (fork + SIGKILL).
add_executable(test_calibration_store test_calibration_store.cpp)
target_link_libraries(test_calibration_store PRIVATE ostd_calibration GTest::gmock GTest::gtest_main)
target_compile_definitions(test_calibration_store PRIVATE OSTD_SOURCE_DIR="${OSTD_SOURCE_DIR}")
gtest_discover_tests(test_calibration_store TEST_PREFIX "calibration." PROPERTIES TIMEOUT 60)

# `ostd calibration list | show | rollback`, through a CLI::App with the commands added,
# as main.cpp adds them.
add_executable(test_calibration_commands test_calibration_commands.cpp)
target_link_libraries(test_calibration_commands PRIVATE ostd_commands ostd_calibration CLI11::CLI11
                      GTest::gmock GTest::gtest_main)
target_compile_definitions(test_calibration_commands PRIVATE OSTD_SOURCE_DIR="${OSTD_SOURCE_DIR}")
gtest_discover_tests(test_calibration_commands TEST_PREFIX "calibration.")

# Hot reload's watcher and reloader (daemon/runtime), without a running daemon.
add_executable(test_calibration_watcher test_calibration_watcher.cpp)
target_link_libraries(test_calibration_watcher PRIVATE ostd_runtime ostd_calibration GTest::gmock
                      GTest::gtest_main)
gtest_discover_tests(test_calibration_watcher TEST_PREFIX "calibration.")

# `ostd calibrate eye` on rendered pairs of views through two known cameras, the SPAAM
# points file, and `ostd calibrate eye | spaam` through a CLI::App as main.cpp adds them.
add_executable(test_eye_calibration_views test_eye_calibration_views.cpp)
target_link_libraries(test_eye_calibration_views PRIVATE ostd_commands ostd_calibration ostd_capture
                      ostd_opencv CLI11::CLI11 GTest::gmock GTest::gtest_main)
gtest_discover_tests(test_eye_calibration_views TEST_PREFIX "calibration." DISCOVERY_TIMEOUT 30)
