# The guidance's geometry against hand-computed figures and analytic surfaces; the
# example case's canal read through the overlay's mesh loader (no GL).
add_executable(test_guidance test_guidance.cpp)
target_link_libraries(test_guidance PRIVATE ostd_guidance ostd_config ostd_overlay GTest::gtest_main)
target_compile_definitions(test_guidance PRIVATE OSTD_SOURCE_DIR="${OSTD_SOURCE_DIR}")
gtest_discover_tests(test_guidance TEST_PREFIX "guidance.")
