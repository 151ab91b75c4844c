# `ostd bench accuracy` and `ostd bench tracking`: the paper's error experiment and the
# tracking speed benchmark against OpenCV's default ArUco pipeline and AprilTag 3.
find_package(apriltag REQUIRED)
add_library(ostd_bench accuracy_experiment.cpp sim_frames.cpp tracking_benchmark.cpp
  warped_marker_frames.cpp independent_experiment.cpp render_benchmark.cpp)
target_link_libraries(ostd_bench
  PUBLIC ostd_config ostd_model ostd_capture ostd_tracking ostd_overlay ostd_opencv Eigen3::Eigen
  PRIVATE ostd_common apriltag::apriltag)
