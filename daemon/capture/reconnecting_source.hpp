#pragma once
// A live camera that may go away: wraps the source of a device (v4l2:, libcamera:) so that a camera
// that disappears, stops delivering or refuses its format never ends the daemon. While
// it is down, next() hands out frames without a picture that say why (Frame::down), a
// few times a second, so the frame loop keeps showing the "no camera" state; meanwhile
// the device is opened again with a growing interval. Restarts are bounded: after
// `attempts` reopen attempts in a row that brought no frame, next() throws, the daemon
// exits non-zero and systemd decides, instead of an endless loop on a camera that is
// really gone. Every loss, failed attempt and recovery is one line in the log (the
// journal on the box).
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "daemon/capture/frame_source.hpp"

namespace ostd::capture {

struct ReconnectOptions {
  int attempts = 10;              // reopen attempts without a frame before giving up
  double first_interval_s = 0.5;  // wait before the first attempt, doubled each time
  double max_interval_s = 5.0;    // up to this
  double down_frame_s = 0.1;      // how often next() returns a frame-less frame meanwhile
  int frame_timeout_ms = 0;       // open_recovering_source: the device source's timeout_ms
};

class ReconnectingSource final : public FrameSource {
 public:
  using Opener = std::function<std::unique_ptr<FrameSource>()>;

  // `name` is the camera's URI, for messages. `open` makes the source and throws
  // CameraError (or ostd::Error, taken as kFailed) when it cannot. The first attempt is
  // made here; when it fails, the source starts down. `on_open` is called with every
  // source opened (the first one too), e.g. to set its exposure again.
  ReconnectingSource(std::string name, Opener open, const ReconnectOptions& options,
                     std::ostream& log, std::function<void(FrameSource&)> on_open = {});

  // A camera frame, or while the camera is down a frame whose `down` says why. Throws
  // CameraError when the attempts are used up.
  std::optional<Frame> next() override;
  uint64_t dropped() const override;
  std::string describe() const override;
  bool is_live() const override { return true; }
  CameraControls* controls() override { return source_ ? source_->controls() : nullptr; }

  bool up() const { return source_ != nullptr; }
  uint64_t losses() const { return losses_; }  // times the camera was lost (not counting start)

 private:
  // Records a failure (fault_ and message_ say which), logs it and schedules the next
  // attempt; throws when the attempts are used up.
  void failed(bool was_up);
  bool try_open();
  Frame down_frame();
  double interval_s(int attempt) const;

  std::string name_;
  Opener open_;
  ReconnectOptions options_;
  std::ostream& log_;
  std::function<void(FrameSource&)> on_open_;
  std::unique_ptr<FrameSource> source_;
  bool delivered_since_open_ = false;
  CameraFault fault_ = CameraFault::kFailed;
  std::string message_;
  int attempt_ = 0;          // failed attempts since the camera last delivered
  int64_t next_try_us_ = 0;  // CLOCK_MONOTONIC
  int64_t down_since_us_ = 0;
  uint64_t dropped_before_ = 0;  // of the sources closed so far
  uint64_t losses_ = 0;
  uint64_t sequence_ = 0;  // of the frames handed out, down or not
};

// The daemon's camera: open_source(), with a device (v4l2:, libcamera:) wrapped in a
// ReconnectingSource so that losing it never ends the daemon. `on_open` is called with
// every source opened (the recorded and simulated ones too). Defined in open_source.cpp,
// the one place that knows the URI schemes.
std::unique_ptr<FrameSource> open_recovering_source(
    const std::string& uri, const config::CameraConfig& cam, const config::SimConfig& sim,
    const config::TrackingConfig& tracking, const std::vector<config::LayoutMarker>& layout,
    const ReconnectOptions& options, std::ostream& log,
    const std::function<void(FrameSource&)>& on_open = {}, const SimTool* tool = nullptr);

}  // namespace ostd::capture
