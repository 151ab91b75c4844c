# `ostd push` and the box's `ostd receive`: the bundle's tar stream (libarchive) with its
# checks, and the releases the box switches between.
pkg_check_modules(LIBARCHIVE REQUIRED IMPORTED_TARGET libarchive)
add_library(ostd_push bundle.cpp releases.cpp)
target_link_libraries(ostd_push PUBLIC ostd_common PRIVATE PkgConfig::LIBARCHIVE)
