# The paper's equations 1–11 (section 4): pure maths on Eigen, no I/O, no OpenCV, so
# that every other module can use it and its tests need nothing but numbers.
add_library(ostd_model STATIC
  camera.cpp
  eye_calibration.cpp
  display_projection.cpp
  eye_camera_solver.cpp
  spaam_solver.cpp
  pivot_solver.cpp
)
target_link_libraries(ostd_model PUBLIC Eigen3::Eigen ostd_common)
