#pragma once
// v4l2:/dev/videoN — a camera through the kernel's V4L2 streaming (mmap) interface,
// without libv4l, so what the driver does is what we see. Single- and multi-planar
// capture devices are both taken. Always hands out the newest frame: every buffer
// already filled is dequeued, the newest kept, the rest requeued and counted as dropped,
// as µStreamer does, because an overlay must show the present.
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "daemon/capture/frame_source.hpp"
#include "daemon/config/config.hpp"

namespace ostd::capture {

class V4l2Controls;

// The field order to ask the driver for. A camera is progressive (kNone); a driver that
// gives fields anyway (an analogue capture card) is honoured whatever it picks: fields
// stored one after the other (SEQ_TB/BT) are woven, and a buffer holding one field
// (ALTERNATE, TOP, BOTTOM) is put on its own rows with the rows between interpolated, so
// a point stays where the camera's calibration expects it. Interlaced frames (both
// fields woven by the driver) are taken as they are.
enum class V4l2Field { kNone, kAny, kInterlaced, kSeqTopBottom, kSeqBottomTop, kAlternate };

struct V4l2Options {
  V4l2Field field = V4l2Field::kNone;
  int buffers = 4;         // asked for with VIDIOC_REQBUFS; the driver may grant more
  int timeout_ms = 0;      // no frame for this long is kNoFrames; 0: the larger of 2 s and
                           // 3 frame intervals
  int bytes_per_line = 0;  // of the luma plane, asked of the driver; 0: its own choice
};

class V4l2Source final : public FrameSource {
 public:
  // Opens and negotiates camera.pixel_format at camera.width × camera.height:
  // VIDIOC_ENUM_FMT must list the format (else kWrongFormat, with every format the
  // device offers in the message) and VIDIOC_TRY_FMT / S_FMT must keep the size (else
  // kWrongFormat, with the sizes it offers for that format). Then asks for camera.fps,
  // maps the buffers and starts streaming. Throws CameraError naming the device.
  V4l2Source(const std::string& device, const config::CameraConfig& cam,
             const V4l2Options& options = {});
  ~V4l2Source() override;
  V4l2Source(const V4l2Source&) = delete;
  V4l2Source& operator=(const V4l2Source&) = delete;

  // Waits at most timeout_ms() for a frame. Throws CameraError: kNoFrames when none came
  // ("no frame from /dev/video0 in 2000 ms"), kDeviceGone when the device went away
  // (unplugged, driver unbound), kFailed on a streaming error.
  std::optional<Frame> next() override;
  uint64_t dropped() const override { return stale_ + corrupt_; }
  std::string describe() const override;
  bool is_live() const override { return true; }
  CameraControls* controls() override;

  // Frames skipped because they did not decode (MJPEG), were short, or the driver
  // flagged them; they are part of dropped() too.
  uint64_t corrupt() const { return corrupt_; }
  int timeout_ms() const { return timeout_ms_; }
  bool multiplanar() const { return multiplanar_; }
  uint32_t fourcc() const { return pixel_format_; }
  uint32_t field() const { return field_; }  // V4L2_FIELD_* as the driver set it
  int bytes_per_line() const { return bytes_per_line_; }
  // Whether the driver stamps buffers with CLOCK_MONOTONIC (else the dequeue time is used).
  bool monotonic_timestamps() const { return monotonic_; }

 private:
  struct Buffer {
    std::array<void*, 8> data{};  // per plane (VIDEO_MAX_PLANES)
    std::array<size_t, 8> length{};
  };
  struct Filled;  // a dequeued buffer's index, planes and flags

  [[noreturn]] void fail(CameraFault fault, const std::string& what) const;
  void negotiate(const config::CameraConfig& cam, const V4l2Options& options);
  void start_streaming(const V4l2Options& options);
  void requeue(uint32_t index);
  bool convert(const Filled& filled, Frame& out) const;
  [[noreturn]] void fail_streaming(const std::string& during, int error) const;
  void close_device() noexcept;

  std::string device_;
  int fd_ = -1;
  bool streaming_ = false;
  bool multiplanar_ = false;
  uint32_t buf_type_ = 0;  // V4L2_BUF_TYPE_VIDEO_CAPTURE or _MPLANE
  uint32_t num_planes_ = 1;
  std::vector<Buffer> buffers_;
  uint32_t pixel_format_ = 0;
  uint32_t field_ = 0;
  std::string requested_format_;
  int width_ = 0, height_ = 0, bytes_per_line_ = 0;
  double requested_fps_ = 0;
  double fps_ = 0;  // as the driver reports it after S_PARM; 0 if it does not say
  std::string card_;
  bool monotonic_ = true;
  bool start_of_exposure_ = false;  // timestamps taken when the exposure started
  int timeout_ms_ = 2000;
  uint64_t sequence_ = 0;
  uint64_t stale_ = 0;
  uint64_t corrupt_ = 0;
  std::unique_ptr<V4l2Controls> controls_;
};

}  // namespace ostd::capture
