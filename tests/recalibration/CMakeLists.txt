# The guided recalibration: its state machine on exact observations, and the whole run
# through the frame loop with the simulated camera and a scripted wearer.
add_library(ostd_wearer_model STATIC wearer_model.cpp)
target_link_libraries(ostd_wearer_model PUBLIC Eigen3::Eigen)

add_executable(test_guided_spaam test_guided_spaam.cpp)
target_link_libraries(test_guided_spaam PRIVATE ostd_recalibration ostd_wearer_model GTest::gtest_main)
gtest_discover_tests(test_guided_spaam TEST_PREFIX "recalibration.")

add_executable(test_recalibration_e2e test_recalibration_e2e.cpp)
target_link_libraries(test_recalibration_e2e PRIVATE
  ostd_runtime ostd_recalibration ostd_wearer_model ostd_e2e_process ostd_opencv GTest::gtest_main)
gtest_discover_tests(test_recalibration_e2e TEST_PREFIX "recalibration." DISCOVERY_TIMEOUT 30
  PROPERTIES TIMEOUT 300)
