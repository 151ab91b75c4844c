#pragma once
// v4l2:/dev/videoN — a camera through the kernel's V4L2 streaming (mmap) interface,
// without libv4l, so what the driver does is what we see. Always hands out the newest
// frame: every buffer already filled is dequeued, the newest kept, the rest requeued and
// counted as dropped, as µStreamer does, because an overlay must show the present.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "daemon/capture/frame_source.hpp"
#include "daemon/config/config.hpp"

namespace ostd::capture {

class V4l2Source final : public FrameSource {
 public:
  // Opens, negotiates camera.pixel_format (YUYV, MJPEG or GREY), size and fps, maps four
  // buffers and starts streaming. If the driver substitutes another of the three formats
  // or another size, the source converts what it gets and says so in describe(); any
  // other format is an error. Throws ostd::Error naming the device.
  V4l2Source(const std::string& device, const config::CameraConfig& cam);
  ~V4l2Source() override;
  V4l2Source(const V4l2Source&) = delete;
  V4l2Source& operator=(const V4l2Source&) = delete;

  // Waits at most timeout_ms() for a frame; a camera that stops delivering is an
  // ostd::Error ("no frame from /dev/video0 in 2000 ms"), so the caller can restart it.
  std::optional<Frame> next() override;
  uint64_t dropped() const override { return stale_ + corrupt_; }
  std::string describe() const override;
  bool is_live() const override { return true; }

  // Frames skipped because they did not decode (MJPEG) or the driver flagged them; they
  // are part of dropped() too.
  uint64_t corrupt() const { return corrupt_; }
  int timeout_ms() const { return timeout_ms_; }

 private:
  struct Buffer {
    void* data = nullptr;
    size_t length = 0;
  };

  [[noreturn]] void fail(const std::string& what) const;
  void requeue(uint32_t index);
  bool convert(uint32_t index, uint32_t bytesused, Frame& out);
  void close_device() noexcept;

  std::string device_;
  int fd_ = -1;
  bool streaming_ = false;
  std::vector<Buffer> buffers_;
  uint32_t pixel_format_ = 0;  // what the driver gave
  std::string requested_format_;
  int width_ = 0, height_ = 0, bytes_per_line_ = 0;
  int requested_width_ = 0, requested_height_ = 0;
  double requested_fps_ = 0;
  double fps_ = 0;  // as the driver reports it after S_PARM; 0 if it does not say
  std::string card_;
  int timeout_ms_ = 2000;
  uint64_t sequence_ = 0;
  uint64_t stale_ = 0;
  uint64_t corrupt_ = 0;
};

}  // namespace ostd::capture
