#include "overlay/picture_buffer.hpp"

#include <opencv2/core.hpp>

#include "daemon/common/error.hpp"

namespace ostd::overlay {

void PictureBuffer::create(int width, int height, const std::string& owner,
                           const std::string& renderer) {
  width_ = width;
  height_ = height;
  GLint max_size = 0;
  glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &max_size);
  if (width > max_size || height > max_size) {
    throw Error(owner + ": " + std::to_string(width) + "x" + std::to_string(height) +
                " exceeds GL_MAX_RENDERBUFFER_SIZE " + std::to_string(max_size));
  }
  glGenRenderbuffers(1, &color_);
  glBindRenderbuffer(GL_RENDERBUFFER, color_);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, width, height);
  glGenRenderbuffers(1, &depth_);
  glBindRenderbuffer(GL_RENDERBUFFER, depth_);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, width, height);
  glGenFramebuffers(1, &framebuffer_);
  glBindFramebuffer(GL_FRAMEBUFFER, framebuffer_);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, color_);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_);
  const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  if (status != GL_FRAMEBUFFER_COMPLETE) {
    throw Error(owner + ": framebuffer incomplete (GL status " + std::to_string(status) + ") on " +
                renderer);
  }
}

void PictureBuffer::release() noexcept {
  if (framebuffer_ != 0) glDeleteFramebuffers(1, &framebuffer_);
  if (color_ != 0) glDeleteRenderbuffers(1, &color_);
  if (depth_ != 0) glDeleteRenderbuffers(1, &depth_);
  framebuffer_ = color_ = depth_ = 0;
}

cv::Mat PictureBuffer::read_pixels(const std::string& owner) const {
  glBindFramebuffer(GL_FRAMEBUFFER, framebuffer_);
  cv::Mat bottom_up(height_, width_, CV_8UC4);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width_, height_, GL_RGBA, GL_UNSIGNED_BYTE, bottom_up.data);
  if (const GLenum error = glGetError(); error != GL_NO_ERROR) {
    throw Error(owner + ": glReadPixels failed with GL error " + std::to_string(error));
  }
  // GL's row 0 is the bottom one; callers (and PNG files) want the top row first.
  cv::Mat top_down;
  cv::flip(bottom_up, top_down, 0);
  return top_down;
}

}  // namespace ostd::overlay
