add_executable(test_exposure test_marker_exposure.cpp)
target_link_libraries(test_exposure PRIVATE ostd_exposure ostd_capture ostd_tracking ostd_bench GTest::gtest_main)
gtest_discover_tests(test_exposure TEST_PREFIX "exposure.")
