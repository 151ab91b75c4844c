add_library(ostd_app
  check_config_command.cpp
  frame_loop.cpp
  latency_stats.cpp
  output_devices.cpp
  pose_json.cpp
  render_command.cpp
  run_command.cpp
  session.cpp
  track_command.cpp)
target_link_libraries(ostd_app
  PUBLIC ostd_config ostd_calibration ostd_model ostd_capture ostd_tracking ostd_overlay
         ostd_common ostd_opencv nlohmann_json::nlohmann_json Eigen3::Eigen)

add_executable(ostd main.cpp)
target_compile_definitions(ostd PRIVATE OSTD_VERSION="${PROJECT_VERSION}")
target_link_libraries(ostd PRIVATE ostd_app CLI11::CLI11)
