#pragma once
// images:DIR and video:FILE — recorded frames played back as if from the camera. They
// are not live: next() decodes the following frame at once and the frame loop paces it.
// Frames keep the size they were recorded at (camera.width/height is not applied), and
// colour frames are converted to grey as OpenCV's BGR→GRAY does it.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>

#include <opencv2/videoio.hpp>

#include "daemon/capture/frame_source.hpp"

namespace ostd::capture {

// A recorded frame has the sizes a camera can have (camera.width and camera.height's
// bounds); a 1×1 image or a header claiming 60000×60000 is refused by name, before
// OpenCV allocates or asserts anything.
inline constexpr int kMinFrameSide = 16, kMaxFrameSide = 8192;
// Empty when width × height is within those bounds; else what a message says, e.g.
// "1×1 pixels; a frame is 16×16 to 8192×8192".
std::string frame_size_problem(int64_t width, int64_t height);
// An 8192×8192 PNG or JPEG of a camera's picture is well under this.
inline constexpr std::uintmax_t kMaxImageBytes = 64 * 1024 * 1024;
// A recording is streamed, not read whole; the cap only keeps a wrong path (a disk
// image, a device) from being taken for one.
inline constexpr std::uintmax_t kMaxVideoBytes = std::uintmax_t{64} << 30;

// The grey image of a PNG or JPEG file's bytes; `where` (the file) starts every message.
// The file's structure is walked first: PNG chunks or JPEG segments must each lie inside
// the file up to IEND or the end-of-image marker, so a file cut short is refused (libjpeg
// would decode a JPEG cut to a tenth of itself without a word), and the size in its
// header must be within the frame bounds above. Throws ostd::Error "WHERE: why".
cv::Mat decode_grey_image(std::string_view bytes, const std::string& where);

// The PNG and JPEG files of a directory (extensions .png .jpg .jpeg in any case), in
// byte-wise order of their names, so zero-padded numbers play in order. Other names are
// skipped; a file with an image name that does not decode (decode_grey_image) is an
// error, because a gap in a recorded sequence would silently change what a test measures.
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

// A video file decoded with FFmpeg through cv::VideoCapture. Only a regular file is
// opened (a FIFO would block FFmpeg), its frames must be within the frame bounds, and a
// file whose container states more frames than it delivers is refused as cut short when
// its end is reached.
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
  int64_t frame_count_ = 0;       // as the container states it; 0 if unknown
  int64_t frames_this_pass_ = 0;  // delivered since the file was (re)opened
};

}  // namespace ostd::capture
