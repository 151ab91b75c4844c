#pragma once
// The picture the renderer draws into: a framebuffer object of the microdisplay's size
// with colour and depth, in the GL ES context current when it is made. Every display
// back-end draws here, so all of them draw the same pixels; they differ only in where
// the picture goes afterwards (nowhere, or a KMS scanout buffer). Internal to overlay/.
#include <GLES3/gl3.h>

#include <string>

#include <opencv2/core/mat.hpp>

namespace ostd::overlay {

class PictureBuffer {
 public:
  PictureBuffer() = default;
  // Throws ostd::Error, starting with `owner` ("offscreen display"), when the size is
  // beyond what GL can hold or the framebuffer is incomplete on `renderer`.
  void create(int width, int height, const std::string& owner, const std::string& renderer);
  // Deletes the GL objects; the context they were made in must be current.
  void release() noexcept;

  GLuint framebuffer() const { return framebuffer_; }
  // The picture as 8-bit RGBA, top row first (GL's row 0 is the bottom one).
  cv::Mat read_pixels(const std::string& owner) const;

 private:
  int width_ = 0, height_ = 0;
  GLuint framebuffer_ = 0;
  GLuint color_ = 0;
  GLuint depth_ = 0;
};

}  // namespace ostd::overlay
