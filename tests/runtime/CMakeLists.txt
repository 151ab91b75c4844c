# The daemon's own logic that needs neither devices nor GL: built from its sources alone.
add_executable(test_render_quality test_render_quality.cpp ${OSTD_SOURCE_DIR}/daemon/runtime/render_quality.cpp)
target_link_libraries(test_render_quality PRIVATE GTest::gtest_main)
gtest_discover_tests(test_render_quality TEST_PREFIX "runtime." DISCOVERY_TIMEOUT 30)
