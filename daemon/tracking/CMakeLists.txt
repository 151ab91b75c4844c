add_library(ostd_tracking marker_tracker.cpp edge_refinement.cpp pose_check.cpp motion_model.cpp
  pose_filter.cpp)
target_link_libraries(ostd_tracking PUBLIC ostd_model ostd_opencv Eigen3::Eigen PRIVATE ostd_common)
