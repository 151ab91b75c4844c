# Calibration files (OpenCV YAML) ↔ model::Calibration, checked on load and on save.
add_library(ostd_calibration STATIC
  calibration_file.cpp
  yaml_limits.cpp
  calibration_store.cpp
  camera_calibration.cpp
  calibration_report.cpp
  eye_calibration_views.cpp
  spaam_points.cpp
)
target_link_libraries(ostd_calibration PUBLIC ostd_model ostd_common PRIVATE ostd_opencv)
