#include <cmath>
#include <cstdio>
#include <system_error>

#include <opencv2/imgproc.hpp>

#include "daemon/capture/file_sources.hpp"
#include "daemon/common/bounded_file.hpp"
#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"

namespace ostd::capture {

namespace fs = std::filesystem;

VideoSource::VideoSource(const std::string& uri, const fs::path& file, bool loop)
    : uri_(uri), file_(file), loop_(loop) {
  // FFmpeg would block on a FIFO and read a device for ever: a regular file only.
  if (const std::string problem = bounded_file_problem(file_, "video", kMaxVideoBytes);
      !problem.empty()) {
    throw Error(uri_ + ": " + problem);
  }
  open();
  width_ = pending_.cols;
  height_ = pending_.rows;
  if (const std::string problem = frame_size_problem(width_, height_); !problem.empty()) {
    throw Error(uri_ + ": frames of " + problem);
  }
  fps_ = cap_.get(cv::CAP_PROP_FPS);
  const double count = cap_.get(cv::CAP_PROP_FRAME_COUNT);
  frame_count_ = std::isfinite(count) && count > 0 && count < 1e12
                     ? static_cast<int64_t>(std::llround(count))
                     : 0;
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
  frames_this_pass_ = 0;
}

std::optional<Frame> VideoSource::next() {
  cv::Mat bgr;
  if (!pending_.empty()) {
    bgr = pending_;
    pending_ = cv::Mat();
  } else if (!cap_.read(bgr) || bgr.empty()) {
    // The container says how many frames it holds; fewer means the file was cut short
    // (a copy that failed), and its last frame may be half decoded: refused, not played.
    if (frame_count_ > 0 && frames_this_pass_ < frame_count_) {
      throw Error(uri_ + ": " + file_.string() + " ends after " +
                  std::to_string(frames_this_pass_) + " of the " + std::to_string(frame_count_) +
                  " frames its container states (cut short?)");
    }
    if (!loop_) return std::nullopt;
    open();
    bgr = pending_;
    pending_ = cv::Mat();
  }
  Frame f;
  if (bgr.cols != width_ || bgr.rows != height_) {
    throw Error(uri_ + ": frame " + std::to_string(frames_this_pass_) + " is " +
                std::to_string(bgr.cols) + "×" + std::to_string(bgr.rows) + ", the first was " +
                std::to_string(width_) + "×" + std::to_string(height_));
  }
  ++frames_this_pass_;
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
