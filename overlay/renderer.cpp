// Draws a case's meshes with one calibrated 3×4 projection. The whole convention lives in
// clip_from_projection(); everything else is ordinary GL ES 3.
#include "overlay/renderer.hpp"

#include <GLES3/gl3.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include <Eigen/Dense>

#include "daemon/common/error.hpp"
#include "overlay/gl_program.hpp"
#include "overlay/guidance_drawer.hpp"
#include "overlay/shaders.hpp"
#include "overlay/text_layer.hpp"

namespace ostd::overlay {
namespace {

// Share of a lit colour that does not depend on the light: keeps faces seen edge-on from
// going black, which on an optical see-through display would make them vanish.
constexpr float kAmbient = 0.3f;
// Depth range margins: the near plane may not reach the eye, and a few millimetres of
// slack keep the tight per-frame range from clipping a surface that touches it.
constexpr double kMinNearMm = 1.0;
constexpr double kDepthMarginMm = 5.0;
// The near plane never comes closer than far / this, so 24 depth bits keep resolving.
constexpr double kMaxDepthRatio = 10000.0;

// The eye (camera centre) of P in marker millimetres, homogeneous: P's null vector.
Eigen::Vector4d eye_of(const Eigen::Matrix<double, 3, 4>& P) {
  Eigen::JacobiSVD<Eigen::Matrix<double, 3, 4>> svd(P, Eigen::ComputeFullV);
  Eigen::Vector4d centre = svd.matrixV().col(3);
  if (std::abs(centre.w()) > 1e-12 * centre.head<3>().norm()) return centre / centre.w();
  return {centre.x(), centre.y(), centre.z(), 0.0};  // affine projection: a direction
}

}  // namespace

IndicatorRect indicator_rect(int display_height) {
  const int size = std::max(kIndicatorMinPx,
                            static_cast<int>(std::lround(kIndicatorHeightShare * display_height)));
  return {size, size, size};
}

IndicatorRect message_origin(int display_height) {
  const IndicatorRect indicator = indicator_rect(display_height);
  return {indicator.column + 2 * indicator.size, indicator.row, indicator.size};
}

IndicatorRect message_bottom_origin(int display_height) {
  const IndicatorRect indicator = indicator_rect(display_height);
  return {indicator.column + 2 * indicator.size, display_height - indicator.row, indicator.size};
}

Eigen::Matrix4d clip_from_projection(const Eigen::Matrix<double, 3, 4>& P, int width, int height,
                                     double near_mm, double far_mm) {
  if (width <= 0 || height <= 0 || !(near_mm > 0.0) || !(far_mm > near_mm)) {
    throw Error("clip_from_projection: needs a positive viewport and 0 < near < far, got " +
                std::to_string(width) + "x" + std::to_string(height) + ", near " +
                std::to_string(near_mm) + " mm, far " + std::to_string(far_mm) + " mm");
  }
  const double depth_scale = P.row(2).head<3>().norm();
  if (!P.allFinite() || !(depth_scale > 0.0)) {
    throw Error("clip_from_projection: P_display_marker has no depth row (not finite or zero)");
  }
  const double w = width;
  const double h = height;
  // P's rows in millimetres of depth: z = p2·X is the depth of X in front of the eye.
  const Eigen::Matrix<double, 3, 4> p = P / depth_scale;
  const Eigen::RowVector4d depth = p.row(2);

  // Pixel u of P (column u's centre at x_window = u + 0.5) to x_ndc = (2u + 1) / w - 1;
  // times the clip w (= depth) this is linear in X.
  // Row v of the picture that read_pixels returns top-down is GL row h - 1 - v, whose
  // centre is at y_window = h - v - 0.5, so y_ndc = (h - 1 - 2v) / h: v grows downward.
  // Depth: the usual perspective map of [near, far] onto [-1, 1].
  Eigen::Matrix4d clip;
  clip.row(0) = (2.0 * p.row(0) + (1.0 - w) * depth) / w;
  clip.row(1) = ((h - 1.0) * depth - 2.0 * p.row(1)) / h;
  clip.row(2) = (far_mm + near_mm) / (far_mm - near_mm) * depth;
  clip(2, 3) -= 2.0 * far_mm * near_mm / (far_mm - near_mm);
  clip.row(3) = depth;
  return clip;
}

struct Renderer::Impl {
  struct GpuObject {
    std::string name;
    GLuint vertex_array = 0;
    GLuint vertex_buffer = 0;
    GLuint index_buffer = 0;
    GLsizei index_count = 0;
    Eigen::Vector4f rgba;
    bool lit = true;
    Eigen::Matrix4d T_marker_object;
    Eigen::Vector3d bound_centre;  // object millimetres
    double bound_radius = 0.0;     // millimetres, before the pose's scale
  };

  // An object with its depth in this frame, for the drawing order.
  struct Ordered {
    const GpuObject* object;
    double depth_mm;
  };

  explicit Impl(Display& d) : display(d) {}

  Display& display;
  GLuint program = 0;
  GLint u_clip_from_object = -1;
  GLint u_marker_from_object = -1;
  GLint u_normal_marker_from_object = -1;
  GLint u_rgba = -1;
  GLint u_lit = -1;
  GLint u_brightness = -1;
  GLint u_ambient = -1;
  GLint u_eye_marker = -1;
  std::vector<GpuObject> objects;
  std::vector<Ordered> order;  // reused every frame, so drawing does not allocate
  // The scan, and the depth of the opaque meshes its rays stop at: a framebuffer of the
  // display's size with a depth texture, drawn before the meshes are.
  std::unique_ptr<VolumeRenderer> volume;
  GLuint depth_framebuffer = 0;
  GLuint depth_texture = 0;
  // The message: the text layer, and the texture of the text last drawn into it.
  std::unique_ptr<TextLayer> text;
  TextLayer::Slot message_slot;
  // The guidance view, made on the first frame that has one.
  std::unique_ptr<GuidanceDrawer> guidance;

  void upload(const SceneObject& object);
  void draw_object(const GpuObject& object, const Eigen::Matrix4d& clip_from_marker,
                   float brightness) const;
  void draw_case(const Eigen::Matrix<double, 3, 4>& P, float brightness);
  void draw_indicator(TrackingState state, float brightness) const;
  void draw_crosshair(const Eigen::Vector2i& px, float brightness) const;
  void fill_rect(int column, int row, int width, int height, const std::array<float, 3>& rgb,
                 float brightness) const;
  void create_depth_target();
  void draw_opaque_depth(const Eigen::Matrix4d& clip_from_marker);
  void draw_message(const std::string& message, bool at_bottom, float brightness);
  void release() noexcept;
};

void Renderer::Impl::upload(const SceneObject& object) {
  const Mesh& mesh = object.mesh;
  if (mesh.positions.empty() || mesh.indices.empty() || mesh.indices.size() % 3 != 0 ||
      mesh.normals.size() != mesh.positions.size()) {
    throw Error("renderer: object \"" + object.name +
                "\" has no triangles or mismatched positions, normals and indices");
  }
  for (const uint32_t index : mesh.indices) {
    if (index >= mesh.positions.size()) {
      throw Error("renderer: object \"" + object.name + "\" has an index past its vertices");
    }
  }
  GpuObject gpu;
  gpu.name = object.name;
  gpu.rgba = object.rgba;
  gpu.lit = object.lit;
  gpu.T_marker_object = object.T_marker_object;
  gpu.index_count = static_cast<GLsizei>(mesh.indices.size());

  Eigen::Vector3f low = mesh.positions.front();
  Eigen::Vector3f high = low;
  std::vector<float> interleaved;
  interleaved.reserve(mesh.positions.size() * 6);
  for (size_t i = 0; i < mesh.positions.size(); ++i) {
    low = low.cwiseMin(mesh.positions[i]);
    high = high.cwiseMax(mesh.positions[i]);
    interleaved.insert(interleaved.end(), mesh.positions[i].data(), mesh.positions[i].data() + 3);
    interleaved.insert(interleaved.end(), mesh.normals[i].data(), mesh.normals[i].data() + 3);
  }
  gpu.bound_centre = (0.5f * (low + high)).cast<double>();
  for (const auto& position : mesh.positions) {
    gpu.bound_radius =
        std::max(gpu.bound_radius, (position.cast<double>() - gpu.bound_centre).norm());
  }

  glGenVertexArrays(1, &gpu.vertex_array);
  glBindVertexArray(gpu.vertex_array);
  glGenBuffers(1, &gpu.vertex_buffer);
  glBindBuffer(GL_ARRAY_BUFFER, gpu.vertex_buffer);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(interleaved.size() * sizeof(float)),
               interleaved.data(), GL_STATIC_DRAW);
  const auto stride = static_cast<GLsizei>(6 * sizeof(float));
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, stride, nullptr);
  glEnableVertexAttribArray(1);
  glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, stride,
                        reinterpret_cast<const void*>(3 * sizeof(float)));
  glGenBuffers(1, &gpu.index_buffer);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, gpu.index_buffer);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER,
               static_cast<GLsizeiptr>(mesh.indices.size() * sizeof(uint32_t)), mesh.indices.data(),
               GL_STATIC_DRAW);
  glBindVertexArray(0);
  // Keep the buffers even if the check below throws, so release() frees them.
  objects.push_back(gpu);
  if (const GLenum error = glGetError(); error != GL_NO_ERROR) {
    throw Error("renderer: uploading object \"" + object.name + "\" failed with GL error " +
                std::to_string(error));
  }
}

void Renderer::Impl::draw_object(const GpuObject& object, const Eigen::Matrix4d& clip_from_marker,
                                 float brightness) const {
  // Composed in double: the calibrated matrix has entries in the hundreds and positions
  // in tens of millimetres, and the 1-pixel registration budget is spent nowhere else.
  const Eigen::Matrix4f clip_from_object =
      (clip_from_marker * object.T_marker_object).cast<float>();
  const Eigen::Matrix4f marker_from_object = object.T_marker_object.cast<float>();
  const Eigen::Matrix3f normal_matrix =
      object.T_marker_object.topLeftCorner<3, 3>().inverse().transpose().cast<float>();
  // Eigen is column-major like GL, so no transpose.
  glUniformMatrix4fv(u_clip_from_object, 1, GL_FALSE, clip_from_object.data());
  glUniformMatrix4fv(u_marker_from_object, 1, GL_FALSE, marker_from_object.data());
  glUniformMatrix3fv(u_normal_marker_from_object, 1, GL_FALSE, normal_matrix.data());
  glUniform4fv(u_rgba, 1, object.rgba.data());
  glUniform1i(u_lit, object.lit ? 1 : 0);
  glUniform1f(u_brightness, brightness);
  glBindVertexArray(object.vertex_array);
  glDrawElements(GL_TRIANGLES, object.index_count, GL_UNSIGNED_INT, nullptr);
}

void Renderer::Impl::release() noexcept {
  for (auto& object : objects) {
    glDeleteBuffers(1, &object.index_buffer);
    glDeleteBuffers(1, &object.vertex_buffer);
    glDeleteVertexArrays(1, &object.vertex_array);
  }
  objects.clear();
  volume.reset();
  glDeleteTextures(1, &depth_texture);
  glDeleteFramebuffers(1, &depth_framebuffer);
  depth_texture = depth_framebuffer = 0;
  if (program != 0) glDeleteProgram(program);
  program = 0;
  TextLayer::release(message_slot);
  text.reset();
  guidance.reset();
}

void Renderer::Impl::create_depth_target() {
  glGenTextures(1, &depth_texture);
  glBindTexture(GL_TEXTURE_2D, depth_texture);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_DEPTH_COMPONENT24, display.width(), display.height(), 0,
               GL_DEPTH_COMPONENT, GL_UNSIGNED_INT, nullptr);
  // Read exactly, texel by texel: the rays compare depths, they do not blend them.
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  GLint presented = 0;
  glGetIntegerv(GL_FRAMEBUFFER_BINDING, &presented);
  glGenFramebuffers(1, &depth_framebuffer);
  glBindFramebuffer(GL_FRAMEBUFFER, depth_framebuffer);
  glFramebufferTexture2D(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_TEXTURE_2D, depth_texture, 0);
  const GLenum none = GL_NONE;
  glDrawBuffers(1, &none);
  const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  glBindFramebuffer(GL_FRAMEBUFFER, static_cast<GLuint>(presented));
  if (status != GL_FRAMEBUFFER_COMPLETE) {
    throw Error("renderer: the depth target for the volume is incomplete (" +
                std::to_string(status) + ")");
  }
}

void Renderer::Impl::draw_opaque_depth(const Eigen::Matrix4d& clip_from_marker) {
  GLint presented = 0;
  glGetIntegerv(GL_FRAMEBUFFER_BINDING, &presented);
  glBindFramebuffer(GL_FRAMEBUFFER, depth_framebuffer);
  glDepthMask(GL_TRUE);
  glClearDepthf(1.0f);
  glClear(GL_DEPTH_BUFFER_BIT);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDisable(GL_BLEND);
  for (const auto& [object, depth] : order) {
    if (object->rgba.w() >= 1.0f) draw_object(*object, clip_from_marker, 1.0f);
  }
  glBindFramebuffer(GL_FRAMEBUFFER, static_cast<GLuint>(presented));
}

Renderer::Renderer(Display& display, const std::vector<SceneObject>& objects,
                   const std::optional<SceneVolume>& volume)
    : impl_(std::make_unique<Impl>(display)) {
  display.make_current();
  try {
    impl_->program = link_program(shaders::kMeshVert, shaders::kMeshFrag, "mesh");
    const GLuint program = impl_->program;
    impl_->u_clip_from_object = glGetUniformLocation(program, "u_clip_from_object");
    impl_->u_marker_from_object = glGetUniformLocation(program, "u_marker_from_object");
    impl_->u_normal_marker_from_object =
        glGetUniformLocation(program, "u_normal_marker_from_object");
    impl_->u_rgba = glGetUniformLocation(program, "u_rgba");
    impl_->u_lit = glGetUniformLocation(program, "u_lit");
    impl_->u_brightness = glGetUniformLocation(program, "u_brightness");
    impl_->u_ambient = glGetUniformLocation(program, "u_ambient");
    impl_->u_eye_marker = glGetUniformLocation(program, "u_eye_marker");
    for (const auto& object : objects) impl_->upload(object);
    if (volume) {
      impl_->volume = std::make_unique<VolumeRenderer>(volume->image, volume->options);
      impl_->create_depth_target();
    }
    impl_->text = std::make_unique<TextLayer>();
  } catch (...) {
    impl_->release();
    throw;
  }
}

Renderer::~Renderer() {
  // GL objects belong to the display's context, which need not be current any more.
  try {
    impl_->display.make_current();
    impl_->release();
  } catch (...) {
    // The context is gone with the display; so are the objects in it.
  }
}

void Renderer::draw(const DrawParams& params) {
  Display& display = impl_->display;
  display.make_current();
  glViewport(0, 0, display.width(), display.height());
  glDepthMask(GL_TRUE);
  glClearColor(0.0f, 0.0f, 0.0f, 1.0f);
  glClearDepthf(1.0f);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  const auto brightness = static_cast<float>(std::clamp(params.brightness, 0.0, 1.0));
  // With kLost (and kNoCamera) nothing of the case is drawn, so a stale overlay never sits on
  // the jaw in the wrong place.
  const bool no_pose =
      params.state == TrackingState::kLost || params.state == TrackingState::kNoCamera;
  if (!no_pose && !params.hide_case && (!impl_->objects.empty() || impl_->volume)) {
    const float case_brightness = params.state == TrackingState::kLowConfidence
                                      ? brightness * static_cast<float>(kLowConfidenceIntensity)
                                      : brightness;
    impl_->draw_case(params.P_display_marker, case_brightness);
  }
  if (params.guidance) {
    if (!impl_->guidance) impl_->guidance = std::make_unique<GuidanceDrawer>();
    impl_->guidance->draw(*params.guidance, params.P_display_marker, !no_pose, display.width(),
                          display.height(), brightness);
  }
  if (params.crosshair_px) impl_->draw_crosshair(*params.crosshair_px, brightness);
  if (params.show_state_indicator) impl_->draw_indicator(params.state, brightness);
  if (!params.message.empty())
    impl_->draw_message(params.message, params.message_at_bottom, brightness);
  if (const GLenum error = glGetError(); error != GL_NO_ERROR) {
    throw Error("renderer: drawing failed with GL error " + std::to_string(error));
  }
}

void Renderer::Impl::draw_case(const Eigen::Matrix<double, 3, 4>& P, float brightness) {
  const double depth_scale = P.row(2).head<3>().norm();
  if (!P.allFinite() || !(depth_scale > 0.0)) {
    throw Error("renderer: P_display_marker has no depth row (not finite or zero) while tracking");
  }

  // A depth range that just holds this frame's objects, for the best depth resolution.
  order.clear();
  double near_mm = std::numeric_limits<double>::infinity();
  double far_mm = -std::numeric_limits<double>::infinity();
  for (const auto& object : objects) {
    const Eigen::Vector4d centre = object.T_marker_object * object.bound_centre.homogeneous();
    const double depth = P.row(2).dot(centre) / depth_scale;
    const double radius =
        object.bound_radius * object.T_marker_object.topLeftCorner<3, 3>().operatorNorm();
    near_mm = std::min(near_mm, depth - radius);
    far_mm = std::max(far_mm, depth + radius);
    order.push_back({&object, depth});
  }
  if (volume) {
    for (const Eigen::Vector3d& corner : volume->corners()) {
      const double depth = P.row(2).dot(corner.homogeneous()) / depth_scale;
      near_mm = std::min(near_mm, depth);
      far_mm = std::max(far_mm, depth);
    }
  }
  far_mm += kDepthMarginMm;
  if (far_mm <= kMinNearMm) return;  // everything is behind the eye
  near_mm = std::max({near_mm - kDepthMarginMm, kMinNearMm, far_mm / kMaxDepthRatio});
  const Eigen::Matrix4d clip_from_marker =
      clip_from_projection(P, display.width(), display.height(), near_mm, far_mm);

  // Opaque objects first, in the case's order; then the translucent ones from far to
  // near, blended over them, so the nerve canal shows through the jaw around it.
  std::stable_sort(order.begin(), order.end(), [](const Ordered& a, const Ordered& b) {
    const bool a_opaque = a.object->rgba.w() >= 1.0f;
    const bool b_opaque = b.object->rgba.w() >= 1.0f;
    if (a_opaque != b_opaque) return a_opaque;
    if (a_opaque) return false;
    return a.depth_mm > b.depth_mm;
  });

  glUseProgram(program);
  const Eigen::Vector4d eye_marker = eye_of(P);
  const Eigen::Vector4f eye = eye_marker.cast<float>();
  glUniform4fv(u_eye_marker, 1, eye.data());
  glUniform1f(u_ambient, kAmbient);
  // No face culling: the y-flip in the clip matrix reverses every triangle's winding, and
  // case meshes come from CAD exports of either winding.
  glDisable(GL_CULL_FACE);
  if (volume) draw_opaque_depth(clip_from_marker);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  bool volume_drawn = false;
  for (const auto& [object, depth] : order) {
    // The scan between the opaque surfaces and the translucent ones: its rays stop at the
    // opaque ones, and the translucent jaw and guide are seen over it.
    if (volume && !volume_drawn && object->rgba.w() < 1.0f) {
      volume->draw(clip_from_marker, eye_marker, depth_texture, display.width(), display.height(),
                   brightness);
      volume_drawn = true;
      glUseProgram(program);
      glEnable(GL_DEPTH_TEST);
    }
    if (object->rgba.w() >= 1.0f) {
      glDisable(GL_BLEND);
      glDepthMask(GL_TRUE);
    } else {
      // Translucent surfaces are depth-tested against the opaque ones but do not hide
      // each other: the far wall of the jaw still shows through the near one.
      glEnable(GL_BLEND);
      glBlendFuncSeparate(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA, GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
      glDepthMask(GL_FALSE);
    }
    draw_object(*object, clip_from_marker, brightness);
  }
  if (volume && !volume_drawn) {
    volume->draw(clip_from_marker, eye_marker, depth_texture, display.width(), display.height(),
                 brightness);
  }
  glDepthMask(GL_TRUE);
  glDisable(GL_BLEND);
  glBindVertexArray(0);
}

VolumeRenderer* Renderer::volume() {
  return impl_->volume.get();
}

void Renderer::Impl::fill_rect(int column, int row, int width, int height,
                               const std::array<float, 3>& rgb, float brightness) const {
  // A scissored clear fills exactly these pixels with one flat colour: no geometry or
  // shader of its own, no lighting, and drawn last it stays visible over whatever the
  // case put there. GL's window rows count from the bottom.
  glEnable(GL_SCISSOR_TEST);
  glScissor(column, display.height() - row - height, width, height);
  glClearColor(rgb[0] * brightness, rgb[1] * brightness, rgb[2] * brightness, 1.0f);
  glClear(GL_COLOR_BUFFER_BIT);
  glDisable(GL_SCISSOR_TEST);
}

void Renderer::Impl::draw_indicator(TrackingState state, float brightness) const {
  if (state == TrackingState::kTracking || !(brightness > 0.0f)) return;
  const std::array<float, 3>& rgb =
      state == TrackingState::kLowConfidence ? kLowConfidenceRgb : kLostRgb;
  const IndicatorRect rect = indicator_rect(display.height());
  fill_rect(rect.column, rect.row, rect.size, rect.size, rgb, brightness);
}

void Renderer::Impl::draw_crosshair(const Eigen::Vector2i& px, float brightness) const {
  if (!(brightness > 0.0f)) return;  // 0 is off, for the crosshair too
  const int span = 2 * kCrosshairArmPx + 1;
  fill_rect(px.x() - kCrosshairArmPx, px.y(), span, 1, kCrosshairRgb, brightness);
  fill_rect(px.x(), px.y() - kCrosshairArmPx, 1, span, kCrosshairRgb, brightness);
}

void Renderer::Impl::draw_message(const std::string& message, bool at_bottom, float brightness) {
  if (!(brightness > 0.0f)) return;
  TextLayer::set(message_slot, message, kMessageHeightShare * display.height(), 1);
  IndicatorRect origin = message_origin(display.height());
  if (at_bottom) {
    origin = message_bottom_origin(display.height());
    origin.row -= message_slot.height;
  }
  text->draw(message_slot, origin.column, origin.row, display.width(), display.height(),
             {brightness, brightness, brightness});
}

}  // namespace ostd::overlay
