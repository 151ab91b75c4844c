# The config and case parsers: the shipped config/ostd.toml, one file per kind of
# mistake, and the case file's placement maths. OpenCV is linked only to cross-check the
# parser's table of dictionary sizes, and toml++ to read the shipped file key by key.
add_executable(test_config
  test_config_parser.cpp
  test_case_parser.cpp
  test_device_config.cpp
  test_tool_parser.cpp
)
target_link_libraries(test_config PRIVATE ostd_config ostd_opencv tomlplusplus::tomlplusplus GTest::gtest_main)
target_compile_definitions(test_config PRIVATE OSTD_SOURCE_DIR="${OSTD_SOURCE_DIR}")
# The prefix lets `ctest -R config` pick out these tests.
gtest_discover_tests(test_config TEST_PREFIX "config.")
