#include <cmath>
#include <cstdio>
#include <system_error>

#include <opencv2/imgproc.hpp>

#include "daemon/capture/file_sources.hpp"
#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"

namespace ostd::capture {

namespace fs = std::filesystem;

VideoSource::VideoSource(const std::string& uri, const fs::path& file, bool loop)
    : uri_(uri), file_(file), loop_(loop) {
  std::error_code ec;
  const fs::file_status st = fs::status(file_, ec);
  if (ec || !fs::exists(st)) {
    throw Error(uri_ + ": cannot open: " + (ec ? ec.message() : "No such file or directory"));
  }
  if (fs::is_directory(st)) throw Error(uri_ + ": cannot open: Is a directory");
  open();
  width_ = static_cast<int>(cap_.get(cv::CAP_PROP_FRAME_WIDTH));
  height_ = static_cast<int>(cap_.get(cv::CAP_PROP_FRAME_HEIGHT));
  fps_ = cap_.get(cv::CAP_PROP_FPS);
  frame_count_ = static_cast<int64_t>(std::llround(cap_.get(cv::CAP_PROP_FRAME_COUNT)));
}

void VideoSource::open() {
  // Reopening rather than seeking to frame 0 restarts every codec correctly, including
  // those whose seek lands on a key frame other than the first.
  cap_.release();
  if (!cap_.open(file_.string(), cv::CAP_FFMPEG)) {
    throw Error(uri_ + ": cannot decode " + file_.string() +
                " with FFmpeg (not a video file, or an unsupported codec)");
  }
  if (!cap_.read(pending_) || pending_.empty()) {
    throw Error(uri_ + ": no decodable frame in " + file_.string());
  }
}

std::optional<Frame> VideoSource::next() {
  cv::Mat bgr;
  if (!pending_.empty()) {
    bgr = pending_;
    pending_ = cv::Mat();
  } else if (!cap_.read(bgr) || bgr.empty()) {
    if (!loop_) return std::nullopt;
    open();
    bgr = pending_;
    pending_ = cv::Mat();
  }
  Frame f;
  if (bgr.channels() == 1) {
    f.gray = bgr;  // VideoCapture hands out a new Mat per read, so no copy is needed
  } else {
    cv::cvtColor(bgr, f.gray, bgr.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  }
  f.t_capture_us = monotonic_us();
  f.sequence = sequence_++;
  return f;
}

std::string VideoSource::describe() const {
  char fps[32];
  std::snprintf(fps, sizeof fps, "%g", fps_);
  std::string d =
      uri_ + " " + std::to_string(width_) + "x" + std::to_string(height_) + " " + fps + " fps";
  if (frame_count_ > 0) d += ", " + std::to_string(frame_count_) + " frames";
  return d + (loop_ ? ", looping" : "");
}

}  // namespace ostd::capture
