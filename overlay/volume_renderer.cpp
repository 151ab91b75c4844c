#include "overlay/volume_renderer.hpp"

#include <GLES3/gl3.h>

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Dense>

#include "daemon/common/error.hpp"
#include "overlay/gl_program.hpp"
#include "overlay/shaders.hpp"

namespace ostd::overlay {
namespace {

constexpr int kTransferEntries = 256;
// Share of a shaded sample's colour that does not depend on the light, as for the meshes.
constexpr float kAmbient = 0.35f;
// The transfer function's opacity is per this length of ray.
constexpr float kOpacityStepMm = 1.0f;
// Empty space is skipped in blocks of this many voxels a side.
constexpr int kBlock = 8;
// A transfer function entry below this opacity shows nothing.
constexpr uint8_t kVisibleAlpha = 1;

TransferFunction::Point point(float value, float r, float g, float b, float a) {
  return {value, {r, g, b, a}};
}

// The transfer function as a table over [lo, hi].
std::vector<uint8_t> tabulate(const TransferFunction& tf, float lo, float hi) {
  std::vector<uint8_t> table(4 * kTransferEntries);
  for (int e = 0; e < kTransferEntries; ++e) {
    const float value = lo + (hi - lo) * static_cast<float>(e) / (kTransferEntries - 1);
    std::array<float, 4> rgba = tf.points.front().rgba;
    if (value >= tf.points.back().value) {
      rgba = tf.points.back().rgba;
    } else {
      for (std::size_t k = 1; k < tf.points.size(); ++k) {
        const TransferFunction::Point& a = tf.points[k - 1];
        const TransferFunction::Point& b = tf.points[k];
        if (value >= a.value && value <= b.value) {
          const float s = b.value > a.value ? (value - a.value) / (b.value - a.value) : 0.0f;
          for (int c = 0; c < 4; ++c) rgba[c] = a.rgba[c] + s * (b.rgba[c] - a.rgba[c]);
          break;
        }
      }
    }
    for (int c = 0; c < 4; ++c) {
      table[static_cast<std::size_t>(4 * e + c)] =
          static_cast<uint8_t>(std::lround(255.0f * std::clamp(rgba[c], 0.0f, 1.0f)));
    }
  }
  return table;
}

}  // namespace

TransferFunction transfer_preset(const std::string& name) {
  TransferFunction tf;
  tf.name = name;
  if (name == "bone") {
    // Cancellous bone (300–700 HU) faint, cortical bone (1000 HU and more) ivory and
    // dense enough to read as a surface.
    tf.points = {point(150, 0.9f, 0.8f, 0.65f, 0.0f), point(400, 0.9f, 0.8f, 0.65f, 0.03f),
                 point(900, 0.95f, 0.9f, 0.8f, 0.25f), point(1600, 1.0f, 0.97f, 0.9f, 0.6f)};
  } else if (name == "soft-tissue") {
    tf.points = {point(-300, 0.8f, 0.4f, 0.35f, 0.0f), point(0, 0.8f, 0.45f, 0.4f, 0.02f),
                 point(150, 0.85f, 0.55f, 0.5f, 0.03f), point(300, 0.9f, 0.85f, 0.75f, 0.05f),
                 point(1200, 1.0f, 0.97f, 0.9f, 0.35f)};
  } else if (name == "canal") {
    // Inside a jaw model the canal is soft tissue (0–100 HU) in bone: the bone is almost
    // clear so the canal, yellow as in the paper's Fig. 9, shows through it. Air around
    // the model (−1000 HU) is clear too.
    tf.max_gradient_per_mm = 800;
    tf.points = {point(-400, 1.0f, 0.85f, 0.1f, 0.0f), point(-100, 1.0f, 0.85f, 0.1f, 0.0f),
                 point(-20, 1.0f, 0.85f, 0.1f, 0.9f),  point(120, 1.0f, 0.85f, 0.1f, 0.9f),
                 point(220, 0.9f, 0.85f, 0.8f, 0.0f),  point(600, 0.9f, 0.85f, 0.8f, 0.01f),
                 point(1500, 1.0f, 0.95f, 0.9f, 0.04f)};
  } else {
    throw Error("volume: unknown transfer function \"" + name +
                "\"; the presets are bone, soft-tissue and canal");
  }
  return tf;
}

struct VolumeRenderer::Impl {
  GLuint program = 0;
  GLuint volume_texture = 0;
  // The reduced-resolution picture and what lays it over the display.
  GLuint composite_program = 0;
  GLuint picture_framebuffer = 0, picture_texture = 0, empty_vertex_array = 0;
  int picture_width = 0, picture_height = 0;
  GLint u_picture = -1;
  GLuint block_texture = 0;
  Eigen::Vector3f blocks_per_unit = Eigen::Vector3f::Ones(), block_lookup = Eigen::Vector3f::Ones();
  float visible_from = -1e30f;
  bool empty = false;  // the transfer function shows nothing of this volume
  Eigen::Vector3f box_lo = Eigen::Vector3f::Zero(), box_hi = Eigen::Vector3f::Ones();
  GLuint transfer_texture = 0;
  GLuint vertex_array = 0, vertex_buffer = 0, index_buffer = 0;
  VolumeRenderOptions options;
  std::array<Eigen::Vector3d, 8> corners;
  Eigen::Matrix4d texture_from_marker = Eigen::Matrix4d::Identity();
  Eigen::Vector3f texel = Eigen::Vector3f::Ones();
  double finest_mm = 1.0, diagonal_mm = 1.0;
  float transfer_lo = 0, transfer_hi = 1;
  struct Uniforms {
    GLint clip_from_marker, texture_from_marker, normal_marker_from_texture, eye, transfer_range,
        step, opacity_step, texel, shading, ambient, brightness, clip_plane, max_steps, viewport,
        volume, transfer, depth, max_gradient, blocks, blocks_per_unit, block_lookup, visible_from,
        box_lo, box_hi;
  } u{};

  void release() noexcept {
    glDeleteBuffers(1, &index_buffer);
    glDeleteBuffers(1, &vertex_buffer);
    glDeleteVertexArrays(1, &vertex_array);
    glDeleteTextures(1, &transfer_texture);
    glDeleteTextures(1, &volume_texture);
    glDeleteTextures(1, &picture_texture);
    glDeleteFramebuffers(1, &picture_framebuffer);
    glDeleteVertexArrays(1, &empty_vertex_array);
    if (composite_program != 0) glDeleteProgram(composite_program);
    composite_program = 0;
    glDeleteTextures(1, &block_texture);
    if (program != 0) glDeleteProgram(program);
    program = 0;
  }
};

VolumeRenderer::VolumeRenderer(const VolumeImage& v, const VolumeRenderOptions& options)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.options = options;
  if (v.nx < 1 || v.ny < 1 || v.nz < 1 ||
      v.values.size() != static_cast<std::size_t>(v.nx) * static_cast<std::size_t>(v.ny) *
                             static_cast<std::size_t>(v.nz)) {
    throw Error("volume: an empty volume, or its values do not fill its grid");
  }
  if (!v.T_marker_voxel.allFinite() ||
      std::abs(v.T_marker_voxel.topLeftCorner<3, 3>().determinant()) < 1e-12) {
    throw Error("volume: its placement in the case frame is singular or not finite");
  }
  if (options.transfer.points.size() < 2) {
    throw Error("volume: transfer function \"" + options.transfer.name +
                "\" needs at least two control points");
  }
  GLint max_size = 0;
  glGetIntegerv(GL_MAX_3D_TEXTURE_SIZE, &max_size);
  if (v.nx > max_size || v.ny > max_size || v.nz > max_size) {
    throw Error("volume: " + std::to_string(v.nx) + "x" + std::to_string(v.ny) + "x" +
                std::to_string(v.nz) + " voxels; this GPU's 3-D textures hold " +
                std::to_string(max_size) + " a side (reduce it at load)");
  }

  // Voxel centre (i, j, k) is texture coordinate ((i, j, k) + 0.5) / n; the box's faces
  // are half a voxel outside the outer centres.
  Eigen::Matrix4d texture_from_voxel = Eigen::Matrix4d::Identity();
  const Eigen::Vector3d n(v.nx, v.ny, v.nz);
  for (int a = 0; a < 3; ++a) {
    texture_from_voxel(a, a) = 1.0 / n[a];
    texture_from_voxel(a, 3) = 0.5 / n[a];
  }
  m.texture_from_marker = texture_from_voxel * v.T_marker_voxel.inverse();
  m.texel = (1.0 / n.array()).matrix().cast<float>();
  m.finest_mm = std::min({v.T_marker_voxel.block<3, 1>(0, 0).norm(),
                          v.T_marker_voxel.block<3, 1>(0, 1).norm(),
                          v.T_marker_voxel.block<3, 1>(0, 2).norm()});
  for (float x : v.values) {
    if (!std::isfinite(x)) throw Error("volume: holds values that are not numbers");
  }

  // The transfer function over its control points, or stretched to the window.
  m.transfer_lo = options.transfer.points.front().value;
  m.transfer_hi = options.transfer.points.back().value;
  TransferFunction stretched = options.transfer;
  if (options.window > 0) {
    const float lo = options.level - 0.5f * options.window;
    const float scale = options.window / (m.transfer_hi - m.transfer_lo);
    for (TransferFunction::Point& p : stretched.points)
      p.value = lo + (p.value - m.transfer_lo) * scale;
    m.transfer_lo = lo;
    m.transfer_hi = lo + options.window;
  }
  if (!(m.transfer_hi > m.transfer_lo)) {
    throw Error("volume: transfer function \"" + options.transfer.name +
                "\" must span a range of values");
  }
  const std::vector<uint8_t> table = tabulate(stretched, m.transfer_lo, m.transfer_hi);
  // The smallest value the transfer function shows anything of: one entry below the first
  // visible one, since entries are interpolated. Everything when the first is visible (it
  // holds for every value below the range too).
  for (int e = 0; e < kTransferEntries; ++e) {
    if (table[static_cast<std::size_t>(4 * e + 3)] >= kVisibleAlpha) {
      m.visible_from = e == 0
                           ? -1e30f
                           : m.transfer_lo + (m.transfer_hi - m.transfer_lo) *
                                                 static_cast<float>(e - 1) / (kTransferEntries - 1);
      break;
    }
    m.visible_from = 1e30f;  // nothing visible at all
  }
  // The largest value of each block, over the block and one voxel around it (linear
  // filtering reaches that far), for skipping empty space.
  const int bx = (v.nx + kBlock - 1) / kBlock, by = (v.ny + kBlock - 1) / kBlock,
            bz = (v.nz + kBlock - 1) / kBlock;
  std::vector<float> block_max(static_cast<std::size_t>(bx) * by * bz, -1e30f);
  for (int k = 0; k < v.nz; ++k) {
    for (int j = 0; j < v.ny; ++j) {
      for (int i = 0; i < v.nx; ++i) {
        const float value = v.values[(static_cast<std::size_t>(k) * v.ny + j) * v.nx + i];
        for (int c = std::max(0, (k - 1) / kBlock); c <= std::min(bz - 1, (k + 1) / kBlock); ++c) {
          for (int b = std::max(0, (j - 1) / kBlock); b <= std::min(by - 1, (j + 1) / kBlock);
               ++b) {
            for (int a = std::max(0, (i - 1) / kBlock); a <= std::min(bx - 1, (i + 1) / kBlock);
                 ++a) {
              float& slot = block_max[(static_cast<std::size_t>(c) * by + b) * bx + a];
              slot = std::max(slot, value);
            }
          }
        }
      }
    }
  }
  m.blocks_per_unit =
      Eigen::Vector3f(static_cast<float>(v.nx) / kBlock, static_cast<float>(v.ny) / kBlock,
                      static_cast<float>(v.nz) / kBlock);
  m.block_lookup = Eigen::Vector3f(static_cast<float>(v.nx) / (kBlock * bx),
                                   static_cast<float>(v.ny) / (kBlock * by),
                                   static_cast<float>(v.nz) / (kBlock * bz));
  // The rays run only through the blocks that hold anything visible: the box around them
  // (and the voxel of apron linear filtering reads) is what is rasterised and marched.
  int lo_block[3] = {bx, by, bz}, hi_block[3] = {-1, -1, -1};
  for (int c = 0; c < bz; ++c) {
    for (int b = 0; b < by; ++b) {
      for (int a = 0; a < bx; ++a) {
        if (block_max[(static_cast<std::size_t>(c) * by + b) * bx + a] < m.visible_from) continue;
        const int at[3] = {a, b, c};
        for (int axis = 0; axis < 3; ++axis) {
          lo_block[axis] = std::min(lo_block[axis], at[axis]);
          hi_block[axis] = std::max(hi_block[axis], at[axis]);
        }
      }
    }
  }
  m.empty = hi_block[0] < 0;
  Eigen::Vector3d box_lo(-0.5, -0.5, -0.5), box_hi = n.array() - 0.5;
  if (!m.empty) {
    for (int axis = 0; axis < 3; ++axis) {
      box_lo[axis] = std::max(-0.5, lo_block[axis] * kBlock - 1.5);
      box_hi[axis] = std::min(n[axis] - 0.5, (hi_block[axis] + 1) * kBlock + 0.5);
    }
  }
  m.box_lo = ((box_lo.array() + 0.5) / n.array()).matrix().cast<float>();
  m.box_hi = ((box_hi.array() + 0.5) / n.array()).matrix().cast<float>();
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector4d ijk((c & 1) ? box_hi.x() : box_lo.x(), (c & 2) ? box_hi.y() : box_lo.y(),
                              (c & 4) ? box_hi.z() : box_lo.z(), 1.0);
    m.corners[static_cast<std::size_t>(c)] = (v.T_marker_voxel * ijk).head<3>();
  }
  m.diagonal_mm = (m.corners[7] - m.corners[0]).norm();
  try {
    m.program = link_program(shaders::kVolumeVert, shaders::kVolumeFrag, "volume");
    m.composite_program =
        link_program(shaders::kCompositeVert, shaders::kCompositeFrag, "composite");
    m.u_picture = glGetUniformLocation(m.composite_program, "u_picture");
    glGenVertexArrays(1, &m.empty_vertex_array);
    const GLuint p = m.program;
    m.u = {glGetUniformLocation(p, "u_clip_from_marker"),
           glGetUniformLocation(p, "u_texture_from_marker"),
           glGetUniformLocation(p, "u_normal_marker_from_texture"),
           glGetUniformLocation(p, "u_eye_marker"),
           glGetUniformLocation(p, "u_transfer_range"),
           glGetUniformLocation(p, "u_step_mm"),
           glGetUniformLocation(p, "u_opacity_step_mm"),
           glGetUniformLocation(p, "u_texel"),
           glGetUniformLocation(p, "u_shading"),
           glGetUniformLocation(p, "u_ambient"),
           glGetUniformLocation(p, "u_brightness"),
           glGetUniformLocation(p, "u_clip_plane"),
           glGetUniformLocation(p, "u_max_steps"),
           glGetUniformLocation(p, "u_viewport"),
           glGetUniformLocation(p, "u_volume"),
           glGetUniformLocation(p, "u_transfer"),
           glGetUniformLocation(p, "u_depth"),
           glGetUniformLocation(p, "u_max_gradient"),
           glGetUniformLocation(p, "u_blocks"),
           glGetUniformLocation(p, "u_blocks_per_unit"),
           glGetUniformLocation(p, "u_block_lookup"),
           glGetUniformLocation(p, "u_visible_from"),
           glGetUniformLocation(p, "u_box_lo"),
           glGetUniformLocation(p, "u_box_hi")};

    glGenTextures(1, &m.volume_texture);
    glBindTexture(GL_TEXTURE_3D, m.volume_texture);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    // Half floats keep Hounsfield units to within 1 HU up to ±2048, and are filterable in
    // GL ES 3.0, unlike 32-bit floats.
    glTexImage3D(GL_TEXTURE_3D, 0, GL_R16F, v.nx, v.ny, v.nz, 0, GL_RED, GL_FLOAT, v.values.data());
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    for (GLenum wrap : {GL_TEXTURE_WRAP_S, GL_TEXTURE_WRAP_T, GL_TEXTURE_WRAP_R}) {
      glTexParameteri(GL_TEXTURE_3D, wrap, GL_CLAMP_TO_EDGE);
    }
    glGenTextures(1, &m.block_texture);
    glBindTexture(GL_TEXTURE_3D, m.block_texture);
    glTexImage3D(GL_TEXTURE_3D, 0, GL_R32F, bx, by, bz, 0, GL_RED, GL_FLOAT, block_max.data());
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    for (GLenum wrap : {GL_TEXTURE_WRAP_S, GL_TEXTURE_WRAP_T, GL_TEXTURE_WRAP_R}) {
      glTexParameteri(GL_TEXTURE_3D, wrap, GL_CLAMP_TO_EDGE);
    }

    glGenTextures(1, &m.transfer_texture);
    glBindTexture(GL_TEXTURE_2D, m.transfer_texture);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, kTransferEntries, 1, 0, GL_RGBA, GL_UNSIGNED_BYTE,
                 table.data());
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);

    // The bounding box: 8 corners, 12 triangles.
    std::vector<float> positions;
    for (const Eigen::Vector3d& c : m.corners) {
      for (int a = 0; a < 3; ++a) positions.push_back(static_cast<float>(c[a]));
    }
    const uint16_t faces[36] = {0, 1, 3, 0, 3, 2, 4, 6, 7, 4, 7, 5, 0, 4, 5, 0, 5, 1,
                                2, 3, 7, 2, 7, 6, 0, 2, 6, 0, 6, 4, 1, 5, 7, 1, 7, 3};
    glGenVertexArrays(1, &m.vertex_array);
    glBindVertexArray(m.vertex_array);
    glGenBuffers(1, &m.vertex_buffer);
    glBindBuffer(GL_ARRAY_BUFFER, m.vertex_buffer);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(positions.size() * sizeof(float)),
                 positions.data(), GL_STATIC_DRAW);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
    glGenBuffers(1, &m.index_buffer);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, m.index_buffer);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER, sizeof faces, faces, GL_STATIC_DRAW);
    glBindVertexArray(0);
    if (const GLenum error = glGetError(); error != GL_NO_ERROR) {
      throw Error("volume: uploading " + std::to_string(v.nx) + "x" + std::to_string(v.ny) + "x" +
                  std::to_string(v.nz) + " voxels failed with GL error " + std::to_string(error) +
                  " (out of GPU memory?)");
    }
  } catch (...) {
    m.release();
    throw;
  }
}

VolumeRenderer::~VolumeRenderer() {
  impl_->release();
}

const std::array<Eigen::Vector3d, 8>& VolumeRenderer::corners() const {
  return impl_->corners;
}

void VolumeRenderer::set_resolution_scale(float scale) {
  impl_->options.resolution_scale = std::clamp(scale, 0.25f, 1.0f);
}

float VolumeRenderer::resolution_scale() const {
  return impl_->options.resolution_scale;
}

void VolumeRenderer::set_step_voxels(float step) {
  impl_->options.step_voxels = std::max(0.1f, step);
}

float VolumeRenderer::step_voxels() const {
  return impl_->options.step_voxels;
}

void VolumeRenderer::draw(const Eigen::Matrix4d& clip_from_marker,
                          const Eigen::Vector4d& eye_marker, unsigned depth_texture, int width,
                          int height, float brightness) {
  Impl& m = *impl_;
  if (m.empty) return;
  const double step_mm = m.options.step_voxels * m.finest_mm;
  glUseProgram(m.program);
  const Eigen::Matrix4f clip = clip_from_marker.cast<float>();
  const Eigen::Matrix4f tex = m.texture_from_marker.cast<float>();
  const Eigen::Matrix3f normal =
      m.texture_from_marker.topLeftCorner<3, 3>().transpose().cast<float>();
  const Eigen::Vector4f eye = eye_marker.cast<float>();
  const Eigen::Vector4f plane = m.options.clip_plane.cast<float>();
  glUniformMatrix4fv(m.u.clip_from_marker, 1, GL_FALSE, clip.data());
  glUniformMatrix4fv(m.u.texture_from_marker, 1, GL_FALSE, tex.data());
  glUniformMatrix3fv(m.u.normal_marker_from_texture, 1, GL_FALSE, normal.data());
  glUniform4fv(m.u.eye, 1, eye.data());
  glUniform2f(m.u.transfer_range, m.transfer_lo, m.transfer_hi);
  glUniform1f(m.u.step, static_cast<float>(step_mm));
  glUniform1f(m.u.opacity_step, kOpacityStepMm);
  glUniform3fv(m.u.texel, 1, m.texel.data());
  glUniform1i(m.u.shading, m.options.shading ? 1 : 0);
  glUniform1f(m.u.max_gradient, m.options.transfer.max_gradient_per_mm);
  glUniform1f(m.u.ambient, kAmbient);
  glUniform1f(m.u.brightness, brightness);
  glUniform4fv(m.u.clip_plane, 1, plane.data());
  glUniform1i(m.u.max_steps, static_cast<int>(std::ceil(m.diagonal_mm / step_mm)) + 2);
  // At a reduced resolution the rays are cast into a picture of their own.
  const float scale = std::clamp(m.options.resolution_scale, 0.25f, 1.0f);
  const bool reduced = scale < 1.0f;
  const int rays_w = reduced ? std::max(1, static_cast<int>(std::ceil(width * scale))) : width;
  const int rays_h = reduced ? std::max(1, static_cast<int>(std::ceil(height * scale))) : height;
  GLint presented = 0;
  glGetIntegerv(GL_FRAMEBUFFER_BINDING, &presented);
  if (reduced) {
    if (m.picture_width != rays_w || m.picture_height != rays_h) {
      if (m.picture_texture == 0) glGenTextures(1, &m.picture_texture);
      glBindTexture(GL_TEXTURE_2D, m.picture_texture);
      glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, rays_w, rays_h, 0, GL_RGBA, GL_UNSIGNED_BYTE,
                   nullptr);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
      if (m.picture_framebuffer == 0) glGenFramebuffers(1, &m.picture_framebuffer);
      glBindFramebuffer(GL_FRAMEBUFFER, m.picture_framebuffer);
      glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, m.picture_texture,
                             0);
      if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
        glBindFramebuffer(GL_FRAMEBUFFER, static_cast<GLuint>(presented));
        throw Error("volume: the reduced-resolution picture's framebuffer is incomplete");
      }
      m.picture_width = rays_w;
      m.picture_height = rays_h;
    }
    glBindFramebuffer(GL_FRAMEBUFFER, m.picture_framebuffer);
    glViewport(0, 0, rays_w, rays_h);
    glClearColor(0, 0, 0, 0);
    glClear(GL_COLOR_BUFFER_BIT);
  }
  glUniform2f(m.u.viewport, static_cast<float>(rays_w), static_cast<float>(rays_h));
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_3D, m.volume_texture);
  glUniform1i(m.u.volume, 0);
  glActiveTexture(GL_TEXTURE1);
  glBindTexture(GL_TEXTURE_2D, m.transfer_texture);
  glUniform1i(m.u.transfer, 1);
  glActiveTexture(GL_TEXTURE2);
  glBindTexture(GL_TEXTURE_2D, depth_texture);
  glUniform1i(m.u.depth, 2);
  glActiveTexture(GL_TEXTURE3);
  glBindTexture(GL_TEXTURE_3D, m.block_texture);
  glUniform1i(m.u.blocks, 3);
  glUniform3fv(m.u.blocks_per_unit, 1, m.blocks_per_unit.data());
  glUniform3fv(m.u.block_lookup, 1, m.block_lookup.data());
  glUniform1f(m.u.visible_from, m.visible_from);
  glUniform3fv(m.u.box_lo, 1, m.box_lo.data());
  glUniform3fv(m.u.box_hi, 1, m.box_hi.data());
  // The rays compare their own depth with the meshes'; the box's faces are not
  // depth-tested. Premultiplied colour over the meshes' colour.
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_CULL_FACE);
  glEnable(GL_BLEND);
  glBlendFunc(GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
  glBindVertexArray(m.vertex_array);
  glDrawElements(GL_TRIANGLES, 36, GL_UNSIGNED_SHORT, nullptr);
  if (reduced) {
    glBindFramebuffer(GL_FRAMEBUFFER, static_cast<GLuint>(presented));
    glViewport(0, 0, width, height);
    glUseProgram(m.composite_program);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, m.picture_texture);
    glUniform1i(m.u_picture, 0);
    glBindVertexArray(m.empty_vertex_array);
    glDrawArrays(GL_TRIANGLES, 0, 3);
  }
  glBindVertexArray(0);
  glDisable(GL_BLEND);
  glActiveTexture(GL_TEXTURE0);
}

}  // namespace ostd::overlay
