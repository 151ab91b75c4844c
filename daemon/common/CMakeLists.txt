add_library(ostd_common INTERFACE)
target_include_directories(ostd_common INTERFACE ${PROJECT_SOURCE_DIR})
