# Frame sources behind one interface (frame_source.hpp); open_source() picks one by URI.
add_library(ostd_capture STATIC
  frame_source.cpp
  open_source.cpp
  reconnecting_source.cpp
  v4l2_controls.cpp
  v4l2_source.cpp
  libcamera_controls.cpp
  libcamera_source.cpp
  images_source.cpp
  video_source.cpp
  sim_scene.cpp
  sim_source.cpp
  sim_tool.cpp
)
# libcamera 0.3 (bookworm-backports) for CSI cameras behind an ISP (libcamera:). Private:
# only the libcamera_*.hpp headers speak its types, and what includes them (the tests)
# links it itself; the rest of the daemon never sees libcamera.
pkg_check_modules(LIBCAMERA REQUIRED IMPORTED_TARGET GLOBAL libcamera>=0.3)
target_link_libraries(ostd_capture PUBLIC ostd_common ostd_opencv Eigen3::Eigen
  # JPEG frames of images: are decoded by libjpeg itself, so that corrupt data is an error.
  PRIVATE JPEG::JPEG PkgConfig::LIBCAMERA)
