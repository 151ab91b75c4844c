# Pose files on their own, so that the fuzz targets (tests/fuzz) need not build the commands.
add_library(ostd_pose_json STATIC pose_json.cpp)
target_link_libraries(ostd_pose_json PUBLIC ostd_common nlohmann_json::nlohmann_json Eigen3::Eigen)

# The ostd binary's subcommands: each parses its options and calls daemon/runtime or the
# modules below it.
add_library(ostd_commands
  calibrate_camera_command.cpp
  calibrate_eye_command.cpp
  calibrate_spaam_command.cpp
  calibrate_tool_command.cpp
  calibration_commands.cpp
  check_config_command.cpp
  push_commands.cpp
  render_command.cpp
  run_command.cpp
  session_commands.cpp
  track_command.cpp)
target_link_libraries(ostd_commands
  PUBLIC ostd_runtime ostd_session_replay ostd_session_report ostd_guidance ostd_pose_json ostd_push ostd_common nlohmann_json::nlohmann_json
         CLI11::CLI11)

# `ostd bench` (with its soak run of the daemon's pipeline) only with OSTD_BENCH: the
# package builds without it, so the daemon on the box does not carry the benchmark's
# baselines (AprilTag) it never runs.
if(OSTD_BENCH)
  target_sources(ostd_commands PRIVATE bench_command.cpp soak_benchmark.cpp)
  target_link_libraries(ostd_commands PRIVATE ostd_bench)
endif()

add_executable(ostd main.cpp)
target_compile_definitions(ostd PRIVATE OSTD_VERSION="${PROJECT_VERSION}"
  $<$<BOOL:${OSTD_BENCH}>:OSTD_WITH_BENCH>)
target_link_libraries(ostd PRIVATE ostd_commands)
