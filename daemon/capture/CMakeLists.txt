# Frame sources behind one interface (frame_source.hpp); open_source() picks one by URI.
add_library(ostd_capture STATIC
  frame_source.cpp
  open_source.cpp
  reconnecting_source.cpp
  v4l2_controls.cpp
  v4l2_source.cpp
  images_source.cpp
  video_source.cpp
  sim_scene.cpp
  sim_source.cpp
)
target_link_libraries(ostd_capture PUBLIC ostd_common ostd_opencv Eigen3::Eigen
  # JPEG frames of images: are decoded by libjpeg itself, so that corrupt data is an error.
  PRIVATE JPEG::JPEG)
