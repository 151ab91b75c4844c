# Session files: written, read back, read by another tool, and what happens when the disk
# is full or the writer is killed.
add_executable(test_session_file test_session_file.cpp)
target_link_libraries(test_session_file PRIVATE ostd_sessions SQLite::SQLite3 GTest::gtest_main)
gtest_discover_tests(test_session_file TEST_PREFIX "sessions." DISCOVERY_TIMEOUT 30)

add_executable(test_report test_report.cpp)
target_link_libraries(test_report PRIVATE ostd_session_report ostd_opencv nlohmann_json::nlohmann_json
  GTest::gtest_main)
gtest_discover_tests(test_report TEST_PREFIX "sessions." DISCOVERY_TIMEOUT 30)
