# Pose files on their own, so that the fuzz targets (tests/fuzz) need not build the app.
add_library(ostd_pose_json STATIC pose_json.cpp)
target_link_libraries(ostd_pose_json PUBLIC ostd_common nlohmann_json::nlohmann_json Eigen3::Eigen)

add_library(ostd_app
  calibrate_camera_command.cpp
  calibrate_eye_command.cpp
  calibrate_spaam_command.cpp
  calibration_commands.cpp
  calibration_watcher.cpp
  check_config_command.cpp
  daemon_pipeline.cpp
  frame_loop.cpp
  latency_stats.cpp
  output_devices.cpp
  push_commands.cpp
  render_quality.cpp
  render_command.cpp
  run_command.cpp
  scan_loading.cpp
  service_runtime.cpp
  session.cpp
  soak_benchmark.cpp
  track_command.cpp)
target_link_libraries(ostd_app
  PUBLIC ostd_pose_json ostd_config ostd_calibration ostd_model ostd_capture ostd_tracking
         ostd_overlay ostd_volume ostd_service ostd_control ostd_push ostd_exposure ostd_controls ostd_recalibration
         ostd_common ostd_opencv nlohmann_json::nlohmann_json Eigen3::Eigen CLI11::CLI11)

# `ostd bench` only with OSTD_BENCH: the package builds without it, so the daemon on the
# box does not carry the benchmark's baselines (AprilTag) it never runs.
if(OSTD_BENCH)
  target_sources(ostd_app PRIVATE bench_command.cpp)
  target_link_libraries(ostd_app PRIVATE ostd_bench)
endif()

add_executable(ostd main.cpp)
target_compile_definitions(ostd PRIVATE OSTD_VERSION="${PROJECT_VERSION}"
  $<$<BOOL:${OSTD_BENCH}>:OSTD_WITH_BENCH>)
target_link_libraries(ostd PRIVATE ostd_app)
