# The renderer's tests: the projection convention, pixel-exact rendering on the
# offscreen display, and the shipped example case.
add_executable(test_overlay
  overlay_test_support.cpp
  test_projection.cpp
  test_render.cpp
  test_no_camera.cpp
  test_example_case.cpp
  test_volume_render.cpp
  test_guidance_view.cpp)
# The guidance view's picture of the example case takes its figures from daemon/guidance.
target_link_libraries(test_overlay PRIVATE ostd_overlay ostd_guidance ostd_session_replay ostd_config tomlplusplus::tomlplusplus
  GTest::gtest_main)
target_compile_definitions(test_overlay PRIVATE
  OSTD_SOURCE_DIR="${OSTD_SOURCE_DIR}"
  OSTD_TEST_OUTPUT_DIR="${CMAKE_CURRENT_BINARY_DIR}"
  OSTD_MAKE_EXAMPLE_CASE="$<TARGET_FILE:make_example_case>")
# The reproducibility test runs the generator.
add_dependencies(test_overlay make_example_case)
gtest_discover_tests(test_overlay TEST_PREFIX "overlay." DISCOVERY_TIMEOUT 30)

# Mesh loading on its own, without GL: a reader of pushed files, whose tests run under
# ASan with leak detection (make test-asan), where Mesa's JIT would report its own.
add_executable(test_mesh_loader test_mesh_loader.cpp overlay_test_support.cpp)
target_link_libraries(test_mesh_loader PRIVATE ostd_overlay tomlplusplus::tomlplusplus GTest::gtest_main)
target_compile_definitions(test_mesh_loader PRIVATE
  OSTD_SOURCE_DIR="${OSTD_SOURCE_DIR}"
  OSTD_TEST_OUTPUT_DIR="${CMAKE_CURRENT_BINARY_DIR}"
  OSTD_MAKE_EXAMPLE_CASE="$<TARGET_FILE:make_example_case>")
gtest_discover_tests(test_mesh_loader TEST_PREFIX "overlay.")
