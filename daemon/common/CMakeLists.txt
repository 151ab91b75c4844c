# Errors and the clock are header-only; the process's memory figures read /proc, and
# bounded_file reads the files people push to the box with their limits.
add_library(ostd_common STATIC process_memory.cpp bounded_file.cpp)
target_include_directories(ostd_common PUBLIC ${PROJECT_SOURCE_DIR})
