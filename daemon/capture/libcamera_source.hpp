#pragma once
// libcamera:CAMERA — a camera through libcamera (CSI sensors behind an ISP, e.g. a
// Raspberry Pi camera), with the standard public API of libcamera 0.3 only. CAMERA is the
// camera's libcamera id or its index in libcamera's list; empty is the first camera.
// Requests are recycled: every completed one goes back to the camera with its buffer,
// carrying the controls set since (exposure, gain). Like v4l2:, it always hands out the
// newest frame; the older completed requests go back at once and are counted as dropped.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "daemon/capture/frame_source.hpp"
#include "daemon/config/config.hpp"

namespace libcamera {
class ControlList;
}

namespace ostd::capture {

// Which camera a libcamera: URI names: an index into libcamera's list, or an id.
using LibcameraCamera = std::variant<size_t, std::string>;

// The part after "libcamera:": empty → index 0, all digits → an index, anything else →
// an id (ids hold '/', ' ', '@' and ':', e.g. "/base/soc/i2c0mux/i2c@1/imx708@1a" or
// "platform/vimc.0 Sensor B"). Throws ostd::Error for digits too many for an index.
LibcameraCamera parse_libcamera_camera(std::string_view rest);

// The index in `ids` (libcamera's cameras, in its order) of the camera `wanted`, or
// CameraError kDeviceGone whose message names the one asked for and lists the cameras
// there are ("libcamera lists no camera" when there is none).
size_t choose_libcamera_camera(const LibcameraCamera& wanted, const std::vector<std::string>& ids);

struct LibcameraOptions {
  int buffers = 4;     // asked for in the stream configuration; the pipeline may adjust it
  int timeout_ms = 0;  // no frame for this long is kNoFrames; 0: the larger of 2 s and
                       // 3 frame intervals
};

class LibcameraSource final : public FrameSource {
 public:
  // Finds the camera (see choose_libcamera_camera), acquires it, and configures one
  // viewfinder stream in camera.pixel_format at camera.width × camera.height: a format
  // the camera does not list, or a configuration libcamera adjusts to another format or
  // size, is kWrongFormat naming what the camera offers. Asks for camera.fps through
  // FrameDurationLimits where the camera has it. Throws CameraError naming the camera.
  LibcameraSource(std::string_view camera, const config::CameraConfig& cam,
                  const LibcameraOptions& options = {});
  ~LibcameraSource() override;
  LibcameraSource(const LibcameraSource&) = delete;
  LibcameraSource& operator=(const LibcameraSource&) = delete;

  // Waits at most timeout_ms() for a completed request. Throws CameraError: kDeviceGone
  // when libcamera reports the camera disconnected, kNoFrames when no frame came in time,
  // kFailed when the camera refuses a request.
  std::optional<Frame> next() override;
  uint64_t dropped() const override;
  std::string describe() const override;
  bool is_live() const override { return true; }
  CameraControls* controls() override;

  // Sends `controls` with the next request that goes back to the camera; what the
  // exposure controls use, open for any control the camera lists (ControlInfoMap).
  void queue_controls(const libcamera::ControlList& controls);

  const std::string& camera_id() const;
  // Frames whose buffer libcamera flagged or that were too short; part of dropped().
  uint64_t corrupt() const;
  int timeout_ms() const;
  // Whether the SensorTimestamp metadata is on CLOCK_MONOTONIC (else the completion
  // time is used, and describe() says so).
  bool sensor_timestamps() const;
  // Completed requests that next() has not taken yet: more than one, and next() drops
  // all but the newest.
  size_t waiting() const;
  // The last frame's metadata as "Name=value" texts (for tests and the log).
  std::vector<std::string> last_metadata() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ostd::capture
