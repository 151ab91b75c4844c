# ostd's exposure loop: the marker's grey levels measured on the refined corners the
# tracker returns, and the camera's exposure and gain set through the capture seam.
add_library(ostd_exposure STATIC marker_exposure.cpp)
target_link_libraries(ostd_exposure
  PUBLIC ostd_config ostd_capture ostd_tracking ostd_opencv
  PRIVATE ostd_common)
