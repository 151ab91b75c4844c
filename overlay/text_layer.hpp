#pragma once
// Lines of text on the display: rasterised once per new text by OpenCV's Hershey font
// into a one-channel texture (no font files), then drawn as one quad, pixel for pixel,
// in a flat colour. The renderer's message and the guidance's figures use it. Internal
// to the overlay library; needs the display's GL context current.
#include <GLES3/gl3.h>

#include <array>
#include <string>

namespace ostd::overlay {

class TextLayer {
 public:
  // One piece of text and its texture; set() redraws it only when the text changes, so
  // a figure that stays costs one quad a frame.
  struct Slot {
    std::string shown;
    GLuint texture = 0;
    int width = 0, height = 0;  // pixels
    bool drawn = false;
  };

  TextLayer();  // links the text program; throws ostd::Error when it does not build
  ~TextLayer();
  TextLayer(const TextLayer&) = delete;
  TextLayer& operator=(const TextLayer&) = delete;

  // Lines ('\n' between them) with letters `letter_px` tall (Hershey simplex's cap
  // height), strokes `thickness` px wide.
  static void set(Slot& slot, const std::string& text, double letter_px, int thickness);
  // The slot's picture with its top-left pixel at (column, row) of a width×height
  // display, in rgb; depth test and blending off.
  void draw(const Slot& slot, int column, int row, int width, int height,
            const std::array<float, 3>& rgb) const;
  static void release(Slot& slot) noexcept;

 private:
  GLuint program_ = 0;
  GLuint vertex_array_ = 0;
  GLint u_rect_ = -1, u_rgb_ = -1, u_sampler_ = -1;
};

}  // namespace ostd::overlay
