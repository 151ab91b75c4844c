cmake_minimum_required(VERSION 3.25)
project(ostd VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

add_compile_options(-Wall -Wextra -Werror)

# `ostd bench` and its baselines (AprilTag); the Debian package turns it off (debian/rules).
option(OSTD_BENCH "Build the benchmarks and `ostd bench`" ON)
# Sanitizer and fuzzing builds, each in a build folder of its own (make test-asan, make
# fuzz; see the README's "Input hardening"). The fuzzing build needs clang (libFuzzer);
# both instrument the project's code, not Debian's libraries, which stay as they ship.
option(OSTD_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(OSTD_FUZZ "Build the libFuzzer targets of tests/fuzz (clang); implies OSTD_SANITIZE" OFF)
if(OSTD_FUZZ OR OSTD_SANITIZE)
  set(OSTD_SANITIZERS -fsanitize=address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_compile_options(${OSTD_SANITIZERS})
  add_link_options(-fsanitize=address,undefined)
  if(OSTD_FUZZ)
    add_compile_options(-fsanitize=fuzzer-no-link)
  endif()
endif()

# Every third-party dependency comes from Debian (see the README for why each one).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d aruco)
find_package(tomlplusplus REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(assimp REQUIRED)
find_package(JPEG REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(EGL REQUIRED IMPORTED_TARGET egl)
pkg_check_modules(GLESV2 REQUIRED IMPORTED_TARGET glesv2)

# OpenCV's CMake package exports plain include paths; mark them SYSTEM so that
# warnings in its headers do not break a -Werror build.
add_library(ostd_opencv INTERFACE)
target_include_directories(ostd_opencv SYSTEM INTERFACE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(ostd_opencv INTERFACE ${OpenCV_LIBS})

# Every project header is included by its path from the repository root,
# e.g. #include "daemon/model/projection.hpp", so a reader always knows where it lives.
include_directories(${PROJECT_SOURCE_DIR})

add_subdirectory(daemon)
add_subdirectory(overlay)
add_subdirectory(systemd)  # what `cmake --install` puts on the box (the Debian package)

include(CTest)
if(BUILD_TESTING)
  if(NOT OSTD_BENCH)
    message(FATAL_ERROR "The tests use the benchmark's code: configure with -DOSTD_BENCH=ON, "
                        "or -DBUILD_TESTING=OFF for a package build")
  endif()
  add_subdirectory(tests)
endif()
