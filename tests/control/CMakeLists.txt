# The control socket: its protocol alone, and ostdctl against the running daemon.
add_executable(test_control_protocol test_control_protocol.cpp)
target_link_libraries(test_control_protocol PRIVATE GTest::gtest_main ostd_control ostd_service)
gtest_discover_tests(test_control_protocol)

add_executable(test_control_daemon test_control_daemon.cpp)
target_compile_definitions(test_control_daemon PRIVATE OSTDCTL_BINARY="$<TARGET_FILE:ostdctl>")
target_link_libraries(test_control_daemon
  PRIVATE GTest::gtest_main ostd_e2e_process ostd_sessions ostd_opencv nlohmann_json::nlohmann_json)
add_dependencies(test_control_daemon ostd ostdctl)
gtest_discover_tests(test_control_daemon DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 300)
