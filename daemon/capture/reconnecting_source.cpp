#include "daemon/capture/reconnecting_source.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>
#include <utility>

#include "daemon/common/clock.hpp"

namespace ostd::capture {
namespace {

std::string seconds(double s) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3g s", s);
  return text;
}

}  // namespace

ReconnectingSource::ReconnectingSource(std::string name, Opener open,
                                       const ReconnectOptions& options, std::ostream& log,
                                       std::function<void(FrameSource&)> on_open)
    : name_(std::move(name)),
      open_(std::move(open)),
      options_(options),
      log_(log),
      on_open_(std::move(on_open)) {
  down_since_us_ = monotonic_us();
  // A camera missing at start is shown and retried like one lost later: at boot it may
  // still be coming up, and the display is the box's only way to say what is wrong.
  if (!try_open()) failed(/*was_up=*/false);
}

double ReconnectingSource::interval_s(int attempt) const {
  const double growth = std::pow(2.0, std::max(0, attempt - 1));
  return std::min(options_.max_interval_s, options_.first_interval_s * growth);
}

bool ReconnectingSource::try_open() {
  try {
    std::unique_ptr<FrameSource> source = open_();
    if (on_open_) on_open_(*source);
    source_ = std::move(source);
    delivered_since_open_ = false;
    return true;
  } catch (const CameraError& e) {
    fault_ = e.fault();
    message_ = e.what();
  } catch (const Error& e) {
    fault_ = CameraFault::kFailed;
    message_ = e.what();
  }
  return false;
}

void ReconnectingSource::failed(bool was_up) {
  if (was_up) {
    // It worked, and this is a new loss: the count of attempts starts again.
    ++losses_;
    attempt_ = 0;
    down_since_us_ = monotonic_us();
  } else {
    ++attempt_;  // an open that failed, or a camera that failed before its first frame
    if (attempt_ >= options_.attempts) {
      const double down_s = static_cast<double>(monotonic_us() - down_since_us_) / 1e6;
      throw CameraError(fault_, "camera " + name_ + ": gave up after " + std::to_string(attempt_) +
                                    " attempts in " + seconds(down_s) + " without a frame; last: " +
                                    to_string(fault_) + ": " + message_);
    }
  }
  const double wait = interval_s(attempt_ + 1);
  log_ << "ostd: camera " << (was_up ? "lost" : "down") << ": " << to_string(fault_) << ": "
       << message_ << "; attempt " << attempt_ + 1 << " of " << options_.attempts << " in "
       << seconds(wait) << std::endl;
  next_try_us_ = monotonic_us() + static_cast<int64_t>(wait * 1e6);
}

Frame ReconnectingSource::down_frame() {
  Frame f;
  f.t_capture_us = monotonic_us();
  f.sequence = sequence_++;
  f.down = CameraDown{fault_, message_, attempt_, options_.attempts};
  return f;
}

std::optional<Frame> ReconnectingSource::next() {
  if (!source_) {
    const int64_t now = monotonic_us();
    if (now < next_try_us_) {
      // Wait a little, then let the loop draw the "no camera" state again.
      const int64_t wait =
          std::min<int64_t>(next_try_us_ - now, static_cast<int64_t>(options_.down_frame_s * 1e6));
      std::this_thread::sleep_for(std::chrono::microseconds(wait));
      return down_frame();
    }
    if (!try_open()) {
      failed(/*was_up=*/false);
      return down_frame();
    }
  }

  std::optional<Frame> frame;
  try {
    frame = source_->next();
  } catch (const Error& e) {
    const auto* camera = dynamic_cast<const CameraError*>(&e);
    fault_ = camera != nullptr ? camera->fault() : CameraFault::kFailed;
    message_ = e.what();
    dropped_before_ += source_->dropped();
    source_.reset();  // closes the device, so a driver that waits for that can reconnect
    failed(/*was_up=*/delivered_since_open_);
    return down_frame();
  }
  if (!frame) return std::nullopt;
  if (!delivered_since_open_) {
    delivered_since_open_ = true;
    if (attempt_ > 0 || losses_ > 0) {
      const double down_s = static_cast<double>(monotonic_us() - down_since_us_) / 1e6;
      log_ << "ostd: camera back: " << source_->describe() << " (" << seconds(down_s)
           << " without frames, " << attempt_ << " failed attempts)" << std::endl;
    }
    attempt_ = 0;
  }
  frame->sequence = sequence_++;
  return frame;
}

uint64_t ReconnectingSource::dropped() const {
  return dropped_before_ + (source_ ? source_->dropped() : 0);
}

std::string ReconnectingSource::describe() const {
  if (source_) return source_->describe();
  return name_ + " (down: " + to_string(fault_) + ")";
}

}  // namespace ostd::capture
