#pragma once
// images:DIR and video:FILE — recorded frames played back as if from the camera. They
// are not live: next() decodes the following frame at once and the frame loop paces it.
// Frames keep the size they were recorded at (camera.width/height is not applied), and
// colour frames are converted to grey as OpenCV's BGR→GRAY does it.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/videoio.hpp>

#include "daemon/capture/frame_source.hpp"

namespace ostd::capture {

// The PNG and JPEG files of a directory (extensions .png .jpg .jpeg in any case), in
// byte-wise order of their names, so zero-padded numbers play in order. Other names are
// skipped; a file with an image name that does not decode is an error, because a gap in
// a recorded sequence would silently change what a test measures.
class ImagesSource final : public FrameSource {
 public:
  // `uri` is "images:DIR", used in messages. Throws ostd::Error when DIR is missing, is
  // not a directory, or holds no image files.
  ImagesSource(const std::string& uri, const std::filesystem::path& dir, bool loop);

  std::optional<Frame> next() override;
  std::string describe() const override;

  const std::vector<std::filesystem::path>& files() const { return files_; }

 private:
  std::string uri_;
  std::vector<std::filesystem::path> files_;
  bool loop_ = false;
  size_t index_ = 0;
  uint64_t sequence_ = 0;
};

// A video file decoded with FFmpeg through cv::VideoCapture.
class VideoSource final : public FrameSource {
 public:
  // `uri` is "video:FILE". Throws ostd::Error when the file is missing, cannot be opened
  // by FFmpeg or has no decodable first frame.
  VideoSource(const std::string& uri, const std::filesystem::path& file, bool loop);

  std::optional<Frame> next() override;
  std::string describe() const override;

 private:
  void open();

  std::string uri_;
  std::filesystem::path file_;
  bool loop_ = false;
  cv::VideoCapture cap_;
  cv::Mat pending_;  // a frame already decoded (the first one, read at open to check it)
  uint64_t sequence_ = 0;
  int width_ = 0, height_ = 0;
  double fps_ = 0;
  int64_t frame_count_ = 0;  // as the container states it; 0 if unknown
};

}  // namespace ostd::capture
