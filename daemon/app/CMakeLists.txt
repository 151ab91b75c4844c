# Pose files on their own, so that the fuzz targets (tests/fuzz) need not build the app.
add_library(ostd_pose_json STATIC pose_json.cpp)
target_link_libraries(ostd_pose_json PUBLIC ostd_common nlohmann_json::nlohmann_json Eigen3::Eigen)

add_library(ostd_app
  bench_command.cpp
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
  render_command.cpp
  run_command.cpp
  session.cpp
  soak_benchmark.cpp
  track_command.cpp)
target_link_libraries(ostd_app
  PRIVATE ostd_bench
  PUBLIC ostd_pose_json ostd_config ostd_calibration ostd_model ostd_capture ostd_tracking ostd_overlay
         ostd_common ostd_opencv nlohmann_json::nlohmann_json Eigen3::Eigen CLI11::CLI11)

add_executable(ostd main.cpp)
target_compile_definitions(ostd PRIVATE OSTD_VERSION="${PROJECT_VERSION}")
target_link_libraries(ostd PRIVATE ostd_app)
