#pragma once
// The seam between the frame loop and whatever produces camera frames. A source hands
// out the newest frame it has; older frames it skipped are counted as dropped, never
// queued, because an optical see-through overlay must show the present, not the past.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "daemon/common/error.hpp"
#include "daemon/config/case.hpp"
#include "daemon/config/config.hpp"

namespace ostd::capture {

class CameraControls;

// Why a live camera gives no frames: what the display says and the journal names.
enum class CameraFault {
  kDeviceGone,   // no such device, unplugged, or the driver went away
  kNoFrames,     // open and streaming, but no frame within the timeout
  kWrongFormat,  // the device does not offer the configured format or size
  kFailed,       // any other failure of the device (permission, streaming error, ...)
};
const char* to_string(CameraFault fault);

// The error a live source throws; what() names the device and what happened.
class CameraError : public Error {
 public:
  CameraError(CameraFault fault, const std::string& what) : Error(what), fault_(fault) {}
  CameraFault fault() const { return fault_; }

 private:
  CameraFault fault_;
};

// Set on a Frame that carries no picture because the camera is down and its source is
// waiting to open it again (see ReconnectingSource).
struct CameraDown {
  CameraFault fault = CameraFault::kFailed;
  std::string message;  // the last error, naming the device
  int attempt = 0;      // reopen attempts so far since the camera was lost
  int max_attempts = 0;
};

struct Frame {
  cv::Mat gray;              // CV_8UC1, camera.width × camera.height
  int64_t t_capture_us = 0;  // CLOCK_MONOTONIC, when the sensor finished the frame
  uint64_t sequence = 0;     // counts from 0 in the order frames were produced
  // sim: only — the marker→camera transform the frame was rendered with (millimetres);
  // with a marker layout (see open_source), the case frame→camera transform T_cam_case.
  std::optional<Eigen::Matrix4d> T_cam_marker_truth;
  // sim: with a tool on the paths that move it — the tool frame→camera transform.
  std::optional<Eigen::Matrix4d> T_cam_tool_truth;
  // Set when there is no picture (gray is empty): the camera is down, and why.
  std::optional<CameraDown> down{};
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // Blocks until a frame is available and returns the newest one; std::nullopt when
  // a finite source (images:, video:, a finished sim path) is exhausted.
  // Throws ostd::Error with the device or file name when capture fails.
  virtual std::optional<Frame> next() = 0;
  // Frames produced but skipped because a newer one was already there.
  virtual uint64_t dropped() const { return 0; }
  // e.g. "v4l2:/dev/video0 640x480 YUYV 30 fps" — for the log and the status line.
  virtual std::string describe() const = 0;
  // True when frames arrive at the device's own pace (v4l2:). A source that is not live
  // (images:, video:, sim:) returns frames as fast as it is asked, and the frame loop
  // paces it to camera.fps, so a test can also run it flat out.
  virtual bool is_live() const { return false; }
  // The camera's exposure and gain, for the exposure loop and manual settings; nullptr
  // when the source has none (images:, video:) or while the camera is down. Valid until
  // the next call of next().
  virtual CameraControls* controls() { return nullptr; }
};

// Opens the source named by a URI (see config::CameraConfig::source). `sim`, `tracking`
// and `layout` are used by sim: only; a non-empty `layout` (the case's markers) makes it
// render those markers in the case frame instead of [tracking]'s one marker. Throws
// ostd::Error naming the URI on failure.
struct SimTool;
// `tool`, sim: only: the tool the simulated camera renders too (sim_tool.hpp).
std::unique_ptr<FrameSource> open_source(const std::string& uri, const config::CameraConfig& cam,
                                         const config::SimConfig& sim,
                                         const config::TrackingConfig& tracking,
                                         const std::vector<config::LayoutMarker>& layout = {},
                                         const SimTool* tool = nullptr);

}  // namespace ostd::capture
