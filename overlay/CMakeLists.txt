# The renderer and its display back-ends. It depends on nothing of the daemon but the
# common error type, so the frame loop can own it without the renderer knowing capture.

# The shaders live as .glsl files (readable, checkable with a GLSL validator) and are
# compiled into the library as string constants, so the binary needs no data files.
set(OSTD_OVERLAY_SHADERS
  ${CMAKE_CURRENT_SOURCE_DIR}/shaders/mesh.vert.glsl
  ${CMAKE_CURRENT_SOURCE_DIR}/shaders/mesh.frag.glsl
  ${CMAKE_CURRENT_SOURCE_DIR}/shaders/volume.vert.glsl
  ${CMAKE_CURRENT_SOURCE_DIR}/shaders/volume.frag.glsl
  ${CMAKE_CURRENT_SOURCE_DIR}/shaders/composite.vert.glsl
  ${CMAKE_CURRENT_SOURCE_DIR}/shaders/composite.frag.glsl
  ${CMAKE_CURRENT_SOURCE_DIR}/shaders/text.vert.glsl
  ${CMAKE_CURRENT_SOURCE_DIR}/shaders/text.frag.glsl
  ${CMAKE_CURRENT_SOURCE_DIR}/shaders/flat.vert.glsl
  ${CMAKE_CURRENT_SOURCE_DIR}/shaders/flat.frag.glsl)
set(OSTD_OVERLAY_SHADERS_CPP ${CMAKE_CURRENT_BINARY_DIR}/shaders_embedded.cpp)
add_custom_command(
  OUTPUT ${OSTD_OVERLAY_SHADERS_CPP}
  COMMAND ${CMAKE_COMMAND} -DOUTPUT=${OSTD_OVERLAY_SHADERS_CPP}
          "-DINPUTS=${OSTD_OVERLAY_SHADERS}" -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_shaders.cmake
  DEPENDS ${OSTD_OVERLAY_SHADERS} ${CMAKE_CURRENT_SOURCE_DIR}/embed_shaders.cmake
  COMMENT "Embedding overlay shaders"
  VERBATIM)

pkg_check_modules(DRM REQUIRED IMPORTED_TARGET libdrm)
pkg_check_modules(GBM REQUIRED IMPORTED_TARGET gbm)
add_library(ostd_overlay STATIC
  offscreen_display.cpp
  drm_display.cpp
  picture_buffer.cpp
  renderer.cpp
  text_layer.cpp
  guidance_view.cpp
  volume_renderer.cpp
  gl_program.cpp
  mesh_loader.cpp
  mesh_check.cpp
  ${OSTD_OVERLAY_SHADERS_CPP})
target_link_libraries(ostd_overlay
  PUBLIC Eigen3::Eigen ostd_opencv ostd_common
  PRIVATE PkgConfig::EGL PkgConfig::GLESV2 PkgConfig::DRM PkgConfig::GBM assimp::assimp)
