#include "overlay/text_layer.hpp"

#include <algorithm>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "overlay/gl_program.hpp"
#include "overlay/shaders.hpp"

namespace ostd::overlay {

TextLayer::TextLayer() : program_(link_program(shaders::kTextVert, shaders::kTextFrag, "text")) {
  u_rect_ = glGetUniformLocation(program_, "u_rect_ndc");
  u_rgb_ = glGetUniformLocation(program_, "u_rgb");
  u_sampler_ = glGetUniformLocation(program_, "u_text");
  glGenVertexArrays(1, &vertex_array_);
}

TextLayer::~TextLayer() {
  if (vertex_array_ != 0) glDeleteVertexArrays(1, &vertex_array_);
  if (program_ != 0) glDeleteProgram(program_);
}

void TextLayer::set(Slot& slot, const std::string& text, double letter_px, int thickness) {
  if (slot.drawn && text == slot.shown) return;
  const double scale = letter_px / 22.0;  // Hershey simplex: 22 px at scale 1
  std::vector<std::string> lines;
  for (size_t start = 0;;) {
    const size_t end = text.find('\n', start);
    lines.push_back(text.substr(start, end == std::string::npos ? end : end - start));
    if (end == std::string::npos) break;
    start = end + 1;
  }
  int baseline = 0;
  const cv::Size letter =
      cv::getTextSize("Ag", cv::FONT_HERSHEY_SIMPLEX, scale, thickness, &baseline);
  const int line_height = letter.height + baseline + 2;
  int width = 1;
  for (const std::string& line : lines) {
    width = std::max(
        width, cv::getTextSize(line, cv::FONT_HERSHEY_SIMPLEX, scale, thickness, &baseline).width);
  }
  cv::Mat picture(line_height * static_cast<int>(lines.size()), width + 2, CV_8UC1, cv::Scalar(0));
  for (size_t i = 0; i < lines.size(); ++i) {
    cv::putText(picture, lines[i], {1, static_cast<int>(i) * line_height + letter.height + 1},
                cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(255), thickness, cv::LINE_AA);
  }
  if (slot.texture == 0) glGenTextures(1, &slot.texture);
  glBindTexture(GL_TEXTURE_2D, slot.texture);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_R8, picture.cols, picture.rows, 0, GL_RED, GL_UNSIGNED_BYTE,
               picture.data);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  slot.shown = text;
  slot.width = picture.cols;
  slot.height = picture.rows;
  slot.drawn = true;
}

void TextLayer::draw(const Slot& slot, int column, int row, int width, int height,
                     const std::array<float, 3>& rgb) const {
  if (!slot.drawn) return;
  // Pixel for pixel at the origin; what does not fit is cut at the edge.
  const double w = width, h = height;
  const auto x0 = static_cast<float>(2.0 * column / w - 1.0);
  const auto x1 = static_cast<float>(2.0 * (column + slot.width) / w - 1.0);
  const auto y_top = static_cast<float>(1.0 - 2.0 * row / h);
  const auto y_bottom = static_cast<float>(1.0 - 2.0 * (row + slot.height) / h);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_BLEND);
  glUseProgram(program_);
  glUniform4f(u_rect_, x0, y_bottom, x1, y_top);
  glUniform3f(u_rgb_, rgb[0], rgb[1], rgb[2]);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, slot.texture);
  glUniform1i(u_sampler_, 0);
  glBindVertexArray(vertex_array_);
  glDrawArrays(GL_TRIANGLE_STRIP, 0, 4);
  glBindVertexArray(0);
}

void TextLayer::release(Slot& slot) noexcept {
  if (slot.texture != 0) glDeleteTextures(1, &slot.texture);
  slot = Slot{};
}

}  // namespace ostd::overlay
