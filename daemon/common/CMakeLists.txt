# Errors and the clock are header-only; the process's memory figures read /proc.
add_library(ostd_common STATIC process_memory.cpp)
target_include_directories(ostd_common PUBLIC ${PROJECT_SOURCE_DIR})
