# The drilling guidance (issue 13): the drill's figures against the case's plan, the
# nerve's distance through a bounding-volume hierarchy (Eigen's unsupported KdBVH, in
# libeigen3-dev), the nerve alarm's rule and the final hole. Geometry only.
add_library(ostd_guidance STATIC guidance.cpp)
target_link_libraries(ostd_guidance PUBLIC Eigen3::Eigen ostd_config ostd_common)
