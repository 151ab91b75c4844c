#include "daemon/capture/v4l2_source.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numeric>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"

namespace ostd::capture {

namespace {

constexpr uint32_t kBufferCount = 4;

// Retries an ioctl interrupted by a signal: the daemon handles SIGTERM and SIGHUP, and
// an interrupted DQBUF must not look like a camera failure.
int xioctl(int fd, unsigned long request, void* arg) {
  int r;
  do {
    r = ::ioctl(fd, request, arg);
  } while (r < 0 && errno == EINTR);
  return r;
}

std::string errno_text(int e) {
  return std::strerror(e);
}

std::string fourcc_text(uint32_t f) {
  std::string s;
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((f >> (8 * i)) & 0xff);
    s += (c >= 0x20 && c < 0x7f) ? c : '?';
  }
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

bool is_jpeg(uint32_t f) {
  return f == V4L2_PIX_FMT_MJPEG || f == V4L2_PIX_FMT_JPEG;
}

bool convertible(uint32_t f) {
  return f == V4L2_PIX_FMT_YUYV || f == V4L2_PIX_FMT_GREY || is_jpeg(f);
}

}  // namespace

void V4l2Source::fail(const std::string& what) const {
  throw Error("v4l2:" + device_ + ": " + what);
}

V4l2Source::V4l2Source(const std::string& device, const config::CameraConfig& cam)
    : device_(device),
      requested_format_(cam.pixel_format),
      requested_width_(cam.width),
      requested_height_(cam.height),
      requested_fps_(cam.fps) {
  uint32_t want = 0;
  if (cam.pixel_format == "YUYV") {
    want = V4L2_PIX_FMT_YUYV;
  } else if (cam.pixel_format == "MJPEG") {
    want = V4L2_PIX_FMT_MJPEG;
  } else if (cam.pixel_format == "GREY") {
    want = V4L2_PIX_FMT_GREY;
  } else {
    fail("unknown pixel_format \"" + cam.pixel_format + "\"; expected YUYV, MJPEG or GREY");
  }
  if (cam.width <= 0 || cam.height <= 0) fail("camera width and height must be positive");

  // Non-blocking, so that a camera that stops delivering ends in poll()'s timeout and
  // never in a DQBUF that waits for ever.
  fd_ = ::open(device_.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) fail("cannot open: " + errno_text(errno));

  // The destructor does not run for a constructor that throws, so undo by hand.
  try {
    v4l2_capability cap{};
    if (xioctl(fd_, VIDIOC_QUERYCAP, &cap) < 0) {
      fail("not a V4L2 device (VIDIOC_QUERYCAP: " + errno_text(errno) + ")");
    }
    card_.assign(reinterpret_cast<const char*>(cap.card),
                 strnlen(reinterpret_cast<const char*>(cap.card), sizeof cap.card));
    const uint32_t caps =
        (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
      fail("\"" + card_ + "\" is not a video capture device" +
           ((caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE) ? " (multi-planar capture is not supported)"
                                                   : ""));
    }
    if (!(caps & V4L2_CAP_STREAMING)) fail("\"" + card_ + "\" does not support streaming I/O");

    v4l2_format fmt{};
    fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    fmt.fmt.pix.width = static_cast<uint32_t>(cam.width);
    fmt.fmt.pix.height = static_cast<uint32_t>(cam.height);
    fmt.fmt.pix.pixelformat = want;
    fmt.fmt.pix.field = V4L2_FIELD_NONE;
    if (xioctl(fd_, VIDIOC_S_FMT, &fmt) < 0) {
      fail("VIDIOC_S_FMT " + std::to_string(cam.width) + "x" + std::to_string(cam.height) + " " +
           cam.pixel_format + ": " + errno_text(errno));
    }
    // S_FMT may substitute what it cannot do; accept what can be converted, name the rest.
    pixel_format_ = fmt.fmt.pix.pixelformat;
    width_ = static_cast<int>(fmt.fmt.pix.width);
    height_ = static_cast<int>(fmt.fmt.pix.height);
    if (!convertible(pixel_format_)) {
      fail("driver offers " + fourcc_text(pixel_format_) + " instead of " + cam.pixel_format +
           "; ostd converts YUYV, MJPEG and GREY");
    }
    if (width_ <= 0 || height_ <= 0) fail("driver set an empty image size");
    const int bpp = pixel_format_ == V4L2_PIX_FMT_YUYV ? 2 : 1;
    bytes_per_line_ = static_cast<int>(fmt.fmt.pix.bytesperline);
    if (bytes_per_line_ < width_ * bpp) bytes_per_line_ = width_ * bpp;

    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(fd_, VIDIOC_G_PARM, &parm) == 0 &&
        (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME) && cam.fps > 0) {
      // Frame interval as an exact fraction in milliframes, e.g. 29.97 fps → 1000/29970.
      uint32_t num = 1000, den = static_cast<uint32_t>(std::lround(cam.fps * 1000.0));
      const uint32_t g = std::gcd(num, den);
      parm.parm.capture.timeperframe.numerator = num / g;
      parm.parm.capture.timeperframe.denominator = den / g;
      // A driver that cannot change its rate keeps its own; describe() reports it.
      (void)xioctl(fd_, VIDIOC_S_PARM, &parm);
    }
    parm = v4l2_streamparm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(fd_, VIDIOC_G_PARM, &parm) == 0 && parm.parm.capture.timeperframe.numerator > 0) {
      fps_ = static_cast<double>(parm.parm.capture.timeperframe.denominator) /
             parm.parm.capture.timeperframe.numerator;
    }
    // Long enough for a slow camera's first frame, and several frame times at low rates.
    if (fps_ > 0) timeout_ms_ = std::max(2000, static_cast<int>(std::ceil(3000.0 / fps_)));

    v4l2_requestbuffers req{};
    req.count = kBufferCount;
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    if (xioctl(fd_, VIDIOC_REQBUFS, &req) < 0) {
      fail(errno == EINVAL ? std::string("does not support mmap streaming")
                           : "VIDIOC_REQBUFS: " + errno_text(errno));
    }
    // With one buffer the driver would have nowhere to write while we convert.
    if (req.count < 2) fail("driver granted only " + std::to_string(req.count) + " buffer");
    buffers_.resize(req.count);
    for (uint32_t i = 0; i < req.count; ++i) {
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      b.index = i;
      if (xioctl(fd_, VIDIOC_QUERYBUF, &b) < 0) fail("VIDIOC_QUERYBUF: " + errno_text(errno));
      void* p = ::mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, b.m.offset);
      if (p == MAP_FAILED) fail("mmap of buffer " + std::to_string(i) + ": " + errno_text(errno));
      buffers_[i] = {p, b.length};
    }
    for (uint32_t i = 0; i < req.count; ++i) {
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      b.index = i;
      if (xioctl(fd_, VIDIOC_QBUF, &b) < 0) fail("VIDIOC_QBUF: " + errno_text(errno));
    }
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(fd_, VIDIOC_STREAMON, &type) < 0) fail("VIDIOC_STREAMON: " + errno_text(errno));
    streaming_ = true;
  } catch (...) {
    close_device();
    throw;
  }
}

V4l2Source::~V4l2Source() {
  close_device();
}

void V4l2Source::close_device() noexcept {
  if (fd_ < 0) return;
  if (streaming_) {
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    (void)xioctl(fd_, VIDIOC_STREAMOFF, &type);
    streaming_ = false;
  }
  for (Buffer& b : buffers_) {
    if (b.data != nullptr) ::munmap(b.data, b.length);
  }
  buffers_.clear();
  ::close(fd_);
  fd_ = -1;
}

void V4l2Source::requeue(uint32_t index) {
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  b.index = index;
  if (xioctl(fd_, VIDIOC_QBUF, &b) < 0) fail("VIDIOC_QBUF: " + errno_text(errno));
}

bool V4l2Source::convert(uint32_t index, uint32_t bytesused, Frame& out) {
  const Buffer& buf = buffers_[index];
  auto* data = static_cast<uint8_t*>(buf.data);
  // Some raw-format drivers leave bytesused at 0; the buffer is then full-sized.
  size_t n = bytesused == 0 && !is_jpeg(pixel_format_) ? buf.length : bytesused;
  n = std::min(n, buf.length);
  if (is_jpeg(pixel_format_)) {
    if (n == 0) return false;
    try {
      out.gray = cv::imdecode(cv::Mat(1, static_cast<int>(n), CV_8UC1, data), cv::IMREAD_GRAYSCALE);
    } catch (const cv::Exception&) {
      return false;
    }
    return !out.gray.empty();
  }
  const int bpp = pixel_format_ == V4L2_PIX_FMT_YUYV ? 2 : 1;
  const size_t need = static_cast<size_t>(bytes_per_line_) * (height_ - 1) + width_ * bpp;
  if (n < need) return false;  // a short frame: the driver stopped mid-image
  if (bpp == 2) {
    // YUYV is Y0 U Y1 V: as two-channel pixels, channel 0 is exactly the luma plane.
    const cv::Mat yuyv(height_, width_, CV_8UC2, data, bytes_per_line_);
    cv::extractChannel(yuyv, out.gray, 0);
  } else {
    cv::Mat(height_, width_, CV_8UC1, data, bytes_per_line_).copyTo(out.gray);
  }
  return true;
}

std::optional<Frame> V4l2Source::next() {
  const int64_t deadline = monotonic_us() + int64_t{timeout_ms_} * 1000;
  for (;;) {
    const int64_t left_us = deadline - monotonic_us();
    pollfd p{fd_, POLLIN, 0};
    const int r = left_us > 0 ? ::poll(&p, 1, static_cast<int>((left_us + 999) / 1000)) : 0;
    if (r < 0) {
      if (errno == EINTR) continue;
      fail("poll: " + errno_text(errno));
    }
    if (r == 0) {
      throw Error("v4l2:" + device_ + ": no frame from " + device_ + " in " +
                  std::to_string(timeout_ms_) + " ms");
    }
    if (!(p.revents & POLLIN)) fail("device error while streaming (unplugged?)");

    // Drain: everything already filled is older than what the driver fills next, so only
    // the last buffer dequeued is worth converting.
    bool have = false;
    v4l2_buffer newest{};
    int64_t dequeued_us = 0;
    for (;;) {
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      if (xioctl(fd_, VIDIOC_DQBUF, &b) < 0) {
        if (errno == EAGAIN) break;
        fail("VIDIOC_DQBUF: " + errno_text(errno));
      }
      if (b.index >= buffers_.size())
        fail("driver returned unknown buffer " + std::to_string(b.index));
      if (b.flags & V4L2_BUF_FLAG_ERROR) {
        ++corrupt_;
        requeue(b.index);
        continue;
      }
      if (have) {
        ++stale_;
        requeue(newest.index);
      }
      newest = b;
      have = true;
      dequeued_us = monotonic_us();
    }
    if (!have) continue;  // woken for a buffer that was flagged bad, or spuriously

    Frame f;
    const bool ok = convert(newest.index, newest.bytesused, f);
    requeue(newest.index);  // the frame owns a copy, so the driver can refill at once
    if (!ok) {
      ++corrupt_;
      continue;
    }
    if ((newest.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) {
      f.t_capture_us =
          int64_t{newest.timestamp.tv_sec} * 1000000 + int64_t{newest.timestamp.tv_usec};
    } else {
      f.t_capture_us = dequeued_us;
    }
    f.sequence = sequence_++;
    return f;
  }
}

std::string V4l2Source::describe() const {
  char fps[32];
  std::snprintf(fps, sizeof fps, "%g", fps_);
  std::string d = "v4l2:" + device_ + " " + std::to_string(width_) + "x" + std::to_string(height_) +
                  " " + fourcc_text(pixel_format_) + " " +
                  (fps_ > 0 ? std::string(fps) + " fps" : std::string("fps unknown"));
  const std::string asked_format = requested_format_ == "MJPEG" ? "MJPG" : requested_format_;
  if (fourcc_text(pixel_format_) != asked_format) d += " (asked " + requested_format_ + ")";
  if (width_ != requested_width_ || height_ != requested_height_) {
    d += " (asked " + std::to_string(requested_width_) + "x" + std::to_string(requested_height_) +
         ")";
  }
  if (fps_ > 0 && requested_fps_ > 0 && std::abs(fps_ - requested_fps_) > 0.01) {
    std::snprintf(fps, sizeof fps, "%g", requested_fps_);
    d += std::string(" (asked ") + fps + " fps)";
  }
  if (!card_.empty()) d += " \"" + card_ + "\"";
  return d;
}

}  // namespace ostd::capture
