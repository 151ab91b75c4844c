add_executable(test_e2e test_cli.cpp ostd_process.cpp)
target_link_libraries(test_e2e PRIVATE GTest::gtest_main ostd_opencv nlohmann_json::nlohmann_json)
target_compile_definitions(test_e2e PRIVATE
  OSTD_BINARY="$<TARGET_FILE:ostd>"
  OSTD_SOURCE_DIR="${OSTD_SOURCE_DIR}"
  OSTD_TEST_TMP="${CMAKE_BINARY_DIR}/test-tmp")
add_dependencies(test_e2e ostd)
gtest_discover_tests(test_e2e DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 600)

add_executable(test_render_cli test_render_cli.cpp ostd_process.cpp)
target_link_libraries(test_render_cli PRIVATE GTest::gtest_main ostd_model ostd_opencv)
target_compile_definitions(test_render_cli PRIVATE
  OSTD_BINARY="$<TARGET_FILE:ostd>"
  OSTD_SOURCE_DIR="${OSTD_SOURCE_DIR}"
  OSTD_TEST_TMP="${CMAKE_BINARY_DIR}/test-tmp")
add_dependencies(test_render_cli ostd)
gtest_discover_tests(test_render_cli DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 300)

# Hot reload of the calibration in a running `ostd run` (started in the background).
add_executable(test_hot_reload test_hot_reload.cpp ostd_process.cpp)
target_link_libraries(test_hot_reload PRIVATE GTest::gtest_main ostd_opencv)
target_compile_definitions(test_hot_reload PRIVATE
  OSTD_BINARY="$<TARGET_FILE:ostd>"
  OSTD_SOURCE_DIR="${OSTD_SOURCE_DIR}"
  OSTD_TEST_TMP="${CMAKE_BINARY_DIR}/test-tmp")
add_dependencies(test_hot_reload ostd)
gtest_discover_tests(test_hot_reload DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 300)

add_executable(test_real_images test_real_images.cpp ostd_process.cpp)
target_link_libraries(test_real_images PRIVATE GTest::gtest_main ostd_calibration)
target_compile_definitions(test_real_images PRIVATE
  OSTD_BINARY="$<TARGET_FILE:ostd>"
  OSTD_SOURCE_DIR="${OSTD_SOURCE_DIR}"
  OSTD_TEST_TMP="${CMAKE_BINARY_DIR}/test-tmp")
add_dependencies(test_real_images ostd)
gtest_discover_tests(test_real_images DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 300)
