#include "daemon/capture/v4l2_source.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numeric>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "daemon/capture/v4l2_controls.hpp"
#include "daemon/capture/v4l2_ioctl.hpp"
#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"

namespace ostd::capture {

namespace {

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

// Where the luma (grey) samples of a format are: every format ostd reads carries a full
// resolution luma plane, which is all the tracker looks at.
struct LumaLayout {
  uint32_t fourcc;
  int bytes_per_pixel;  // of the plane the luma is in
  int offset;           // byte of a pixel that is the luma
  bool jpeg;
};
constexpr LumaLayout kReadable[] = {
    {V4L2_PIX_FMT_YUYV, 2, 0, false},    {V4L2_PIX_FMT_YVYU, 2, 0, false},
    {V4L2_PIX_FMT_UYVY, 2, 1, false},    {V4L2_PIX_FMT_VYUY, 2, 1, false},
    {V4L2_PIX_FMT_GREY, 1, 0, false},    {V4L2_PIX_FMT_NV12, 1, 0, false},
    {V4L2_PIX_FMT_NV21, 1, 0, false},    {V4L2_PIX_FMT_NV16, 1, 0, false},
    {V4L2_PIX_FMT_NV61, 1, 0, false},    {V4L2_PIX_FMT_YUV420, 1, 0, false},
    {V4L2_PIX_FMT_YVU420, 1, 0, false},  {V4L2_PIX_FMT_YUV422P, 1, 0, false},
    {V4L2_PIX_FMT_NV12M, 1, 0, false},   {V4L2_PIX_FMT_NV21M, 1, 0, false},
    {V4L2_PIX_FMT_NV16M, 1, 0, false},   {V4L2_PIX_FMT_NV61M, 1, 0, false},
    {V4L2_PIX_FMT_YUV420M, 1, 0, false}, {V4L2_PIX_FMT_YVU420M, 1, 0, false},
    {V4L2_PIX_FMT_MJPEG, 1, 0, true},    {V4L2_PIX_FMT_JPEG, 1, 0, true},
};

const LumaLayout* readable(uint32_t fourcc) {
  for (const LumaLayout& l : kReadable)
    if (l.fourcc == fourcc) return &l;
  return nullptr;
}

// The V4L2 formats that a camera.pixel_format value accepts, best first: a multi-planar
// device may offer the same layout in separate memory planes (the "M" formats).
std::vector<uint32_t> fourccs_for(const std::string& name) {
  if (name == "YUYV") return {V4L2_PIX_FMT_YUYV};
  if (name == "UYVY") return {V4L2_PIX_FMT_UYVY};
  if (name == "GREY") return {V4L2_PIX_FMT_GREY};
  if (name == "NV12") return {V4L2_PIX_FMT_NV12, V4L2_PIX_FMT_NV12M};
  if (name == "YU12") return {V4L2_PIX_FMT_YUV420, V4L2_PIX_FMT_YUV420M};
  if (name == "MJPEG") return {V4L2_PIX_FMT_MJPEG, V4L2_PIX_FMT_JPEG};
  return {};
}
constexpr const char* kConfigFormats = "YUYV, UYVY, GREY, NV12, YU12 or MJPEG";

std::string size_text(uint32_t w, uint32_t h) {
  return std::to_string(w) + "x" + std::to_string(h);
}

uint32_t v4l2_field(V4l2Field f) {
  switch (f) {
    case V4l2Field::kNone:
      return V4L2_FIELD_NONE;
    case V4l2Field::kAny:
      return V4L2_FIELD_ANY;
    case V4l2Field::kInterlaced:
      return V4L2_FIELD_INTERLACED;
    case V4l2Field::kSeqTopBottom:
      return V4L2_FIELD_SEQ_TB;
    case V4l2Field::kSeqBottomTop:
      return V4L2_FIELD_SEQ_BT;
    case V4l2Field::kAlternate:
      return V4L2_FIELD_ALTERNATE;
  }
  return V4L2_FIELD_NONE;
}

const char* field_text(uint32_t f) {
  switch (f) {
    case V4L2_FIELD_NONE:
      return "progressive";
    case V4L2_FIELD_INTERLACED:
      return "interlaced";
    case V4L2_FIELD_INTERLACED_TB:
      return "interlaced top first";
    case V4L2_FIELD_INTERLACED_BT:
      return "interlaced bottom first";
    case V4L2_FIELD_SEQ_TB:
      return "fields top then bottom";
    case V4L2_FIELD_SEQ_BT:
      return "fields bottom then top";
    case V4L2_FIELD_ALTERNATE:
      return "alternate fields";
    case V4L2_FIELD_TOP:
      return "top field only";
    case V4L2_FIELD_BOTTOM:
      return "bottom field only";
    default:
      return "unknown field order";
  }
}

// Buffers that hold one field each: half the frame's rows.
bool one_field_per_buffer(uint32_t f) {
  return f == V4L2_FIELD_ALTERNATE || f == V4L2_FIELD_TOP || f == V4L2_FIELD_BOTTOM;
}

bool field_supported(uint32_t f) {
  switch (f) {
    case V4L2_FIELD_NONE:
    case V4L2_FIELD_INTERLACED:
    case V4L2_FIELD_INTERLACED_TB:
    case V4L2_FIELD_INTERLACED_BT:
    case V4L2_FIELD_SEQ_TB:
    case V4L2_FIELD_SEQ_BT:
    case V4L2_FIELD_ALTERNATE:
    case V4L2_FIELD_TOP:
    case V4L2_FIELD_BOTTOM:
      return true;
    default:
      return false;
  }
}

struct OfferedFormat {
  uint32_t fourcc;
  std::string description;
};

std::vector<OfferedFormat> enum_formats(int fd, uint32_t type) {
  std::vector<OfferedFormat> out;
  for (uint32_t i = 0; i < 256; ++i) {
    v4l2_fmtdesc d{};
    d.index = i;
    d.type = type;
    if (xioctl(fd, VIDIOC_ENUM_FMT, &d) < 0) break;
    out.push_back({d.pixelformat, reinterpret_cast<const char*>(d.description)});
  }
  return out;
}

// "YUYV, MJPG, ..." with the ones ostd reads first, so a long list still shows them.
std::string offered_text(const std::vector<OfferedFormat>& offered) {
  std::vector<std::string> ours, others;
  for (const OfferedFormat& f : offered) {
    (readable(f.fourcc) ? ours : others).push_back(fourcc_text(f.fourcc));
  }
  std::string s;
  auto add = [&](const std::string& x) { s += (s.empty() ? "" : ", ") + x; };
  for (const std::string& f : ours) add(f);
  constexpr size_t kMaxOthers = 12;
  for (size_t i = 0; i < others.size() && i < kMaxOthers; ++i) add(others[i]);
  if (others.size() > kMaxOthers)
    add("and " + std::to_string(others.size() - kMaxOthers) + " more that ostd does not read");
  return s.empty() ? "no formats at all" : s;
}

// The frame sizes the device offers for a format, as text; empty when it does not say.
std::string offered_sizes(int fd, uint32_t fourcc) {
  std::string s;
  for (uint32_t i = 0; i < 64; ++i) {
    v4l2_frmsizeenum e{};
    e.index = i;
    e.pixel_format = fourcc;
    if (xioctl(fd, VIDIOC_ENUM_FRAMESIZES, &e) < 0) break;
    if (e.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
      s += (s.empty() ? "" : ", ") + size_text(e.discrete.width, e.discrete.height);
    } else {
      const v4l2_frmsize_stepwise& w = e.stepwise;
      s += "from " + size_text(w.min_width, w.min_height) + " to " +
           size_text(w.max_width, w.max_height);
      if (e.type == V4L2_FRMSIZE_TYPE_STEPWISE)
        s += " in steps of " + size_text(w.step_width, w.step_height);
      break;
    }
  }
  return s;
}

bool is_gone_errno(int e) {
  return e == ENODEV || e == ENXIO || e == ENOENT;
}

}  // namespace

// A buffer as DQBUF returned it, with its planes' sizes copied out of the ioctl's arrays.
struct V4l2Source::Filled {
  uint32_t index = 0;
  uint32_t flags = 0;
  uint32_t field = 0;
  timeval timestamp{};
  std::array<uint32_t, 8> bytesused{};
  std::array<uint32_t, 8> data_offset{};
};

void V4l2Source::fail(CameraFault fault, const std::string& what) const {
  throw CameraError(fault, "v4l2:" + device_ + ": " + what);
}

V4l2Source::V4l2Source(const std::string& device, const config::CameraConfig& cam,
                       const V4l2Options& options)
    : device_(device), requested_format_(cam.pixel_format), requested_fps_(cam.fps) {
  if (fourccs_for(cam.pixel_format).empty()) {
    fail(CameraFault::kWrongFormat,
         "unknown pixel_format \"" + cam.pixel_format + "\"; expected " + kConfigFormats);
  }
  if (cam.width <= 0 || cam.height <= 0) {
    fail(CameraFault::kWrongFormat, "camera width and height must be positive");
  }

  // Non-blocking, so that a camera that stops delivering ends in poll()'s timeout and
  // never in a DQBUF that waits for ever.
  fd_ = ::open(device_.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) {
    const int e = errno;
    fail(is_gone_errno(e) ? CameraFault::kDeviceGone : CameraFault::kFailed,
         "cannot open: " + errno_text(e));
  }

  // The destructor does not run for a constructor that throws, so undo by hand.
  try {
    negotiate(cam, options);
    controls_ = std::make_unique<V4l2Controls>(fd_, "v4l2:" + device_);
    start_streaming(options);
  } catch (...) {
    close_device();
    throw;
  }
}

void V4l2Source::negotiate(const config::CameraConfig& cam, const V4l2Options& options) {
  v4l2_capability cap{};
  if (xioctl(fd_, VIDIOC_QUERYCAP, &cap) < 0) {
    const int e = errno;
    if (is_gone_errno(e)) fail(CameraFault::kDeviceGone, "device gone (VIDIOC_QUERYCAP)");
    fail(CameraFault::kFailed, "not a V4L2 device (VIDIOC_QUERYCAP: " + errno_text(e) + ")");
  }
  card_.assign(reinterpret_cast<const char*>(cap.card),
               strnlen(reinterpret_cast<const char*>(cap.card), sizeof cap.card));
  const uint32_t caps =
      (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  if (caps & V4L2_CAP_VIDEO_CAPTURE) {
    buf_type_ = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  } else if (caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE) {
    buf_type_ = V4L2_BUF_TYPE_VIDEO_CAPTURE_MPLANE;
    multiplanar_ = true;
  } else {
    fail(CameraFault::kFailed, "\"" + card_ + "\" is not a video capture device");
  }
  if (!(caps & V4L2_CAP_STREAMING)) {
    fail(CameraFault::kFailed, "\"" + card_ + "\" does not support streaming I/O");
  }

  // The format: one the device lists and ostd reads, or a message listing what it has.
  const std::vector<OfferedFormat> offered = enum_formats(fd_, buf_type_);
  uint32_t want = 0;
  for (const uint32_t f : fourccs_for(cam.pixel_format)) {
    const bool listed = std::any_of(offered.begin(), offered.end(),
                                    [&](const OfferedFormat& o) { return o.fourcc == f; });
    if (listed) {
      want = f;
      break;
    }
  }
  if (want == 0) {
    fail(CameraFault::kWrongFormat, "\"" + card_ + "\" does not offer pixel_format " +
                                        cam.pixel_format + "; it offers " + offered_text(offered) +
                                        " (camera.pixel_format may be " + kConfigFormats + ")");
  }

  v4l2_format fmt{};
  fmt.type = buf_type_;
  if (multiplanar_) {
    fmt.fmt.pix_mp.width = static_cast<uint32_t>(cam.width);
    fmt.fmt.pix_mp.height = static_cast<uint32_t>(cam.height);
    fmt.fmt.pix_mp.pixelformat = want;
    fmt.fmt.pix_mp.field = v4l2_field(options.field);
    fmt.fmt.pix_mp.num_planes = 1;
    fmt.fmt.pix_mp.plane_fmt[0].bytesperline = static_cast<uint32_t>(options.bytes_per_line);
  } else {
    fmt.fmt.pix.width = static_cast<uint32_t>(cam.width);
    fmt.fmt.pix.height = static_cast<uint32_t>(cam.height);
    fmt.fmt.pix.pixelformat = want;
    fmt.fmt.pix.field = v4l2_field(options.field);
    fmt.fmt.pix.bytesperline = static_cast<uint32_t>(options.bytes_per_line);
  }
  auto got_size = [&](const v4l2_format& f) {
    return multiplanar_ ? std::pair(f.fmt.pix_mp.width, f.fmt.pix_mp.height)
                        : std::pair(f.fmt.pix.width, f.fmt.pix.height);
  };
  auto got_format = [&](const v4l2_format& f) {
    return multiplanar_ ? f.fmt.pix_mp.pixelformat : f.fmt.pix.pixelformat;
  };
  const std::string asked = size_text(cam.width, cam.height) + " " + cam.pixel_format;
  auto check = [&](const v4l2_format& f, const char* how) {
    const auto [w, h] = got_size(f);
    if (got_format(f) != want) {
      fail(CameraFault::kWrongFormat, std::string(how) + " turned " + cam.pixel_format + " into " +
                                          fourcc_text(got_format(f)) + "; it offers " +
                                          offered_text(offered));
    }
    if (static_cast<int>(w) != cam.width || static_cast<int>(h) != cam.height) {
      std::string sizes = offered_sizes(fd_, want);
      fail(CameraFault::kWrongFormat,
           "\"" + card_ + "\" does not offer " + size_text(cam.width, cam.height) + " in " +
               fourcc_text(want) + " (" + how + " gave " + size_text(w, h) + "); " +
               (sizes.empty() ? "it lists no frame sizes" : "it offers " + sizes) +
               "; set camera.width and camera.height to a size it offers, and calibrate the "
               "camera at that size");
    }
  };
  // TRY_FMT first: it changes nothing on the device, so a refused size leaves another
  // program's settings alone. Drivers without it go straight to S_FMT.
  v4l2_format tried = fmt;
  if (xioctl(fd_, VIDIOC_TRY_FMT, &tried) == 0) check(tried, "VIDIOC_TRY_FMT");
  if (xioctl(fd_, VIDIOC_S_FMT, &fmt) < 0) {
    const int e = errno;
    fail(e == EBUSY ? CameraFault::kFailed : CameraFault::kWrongFormat,
         "VIDIOC_S_FMT " + asked + ": " + errno_text(e) +
             (e == EBUSY ? " (another program is using the camera)" : ""));
  }
  check(fmt, "VIDIOC_S_FMT");
  pixel_format_ = got_format(fmt);
  std::tie(width_, height_) = [&] {
    const auto [w, h] = got_size(fmt);
    return std::pair(static_cast<int>(w), static_cast<int>(h));
  }();
  field_ = multiplanar_ ? fmt.fmt.pix_mp.field : fmt.fmt.pix.field;
  if (field_ == V4L2_FIELD_ANY) field_ = V4L2_FIELD_NONE;  // a driver that does not say
  if (!field_supported(field_)) {
    fail(CameraFault::kWrongFormat,
         "driver set field order " + std::to_string(field_) + ", which ostd does not read");
  }
  if (one_field_per_buffer(field_) && height_ % 2 != 0) {
    fail(CameraFault::kWrongFormat, "fields of an odd frame height " + std::to_string(height_));
  }
  const LumaLayout* layout = readable(pixel_format_);
  num_planes_ = multiplanar_ ? std::max<uint32_t>(1, fmt.fmt.pix_mp.num_planes) : 1;
  bytes_per_line_ = static_cast<int>(multiplanar_ ? fmt.fmt.pix_mp.plane_fmt[0].bytesperline
                                                  : fmt.fmt.pix.bytesperline);
  if (!layout->jpeg && bytes_per_line_ < width_ * layout->bytes_per_pixel) {
    bytes_per_line_ = width_ * layout->bytes_per_pixel;  // drivers that leave it at 0
  }

  v4l2_streamparm parm{};
  parm.type = buf_type_;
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
  parm.type = buf_type_;
  if (xioctl(fd_, VIDIOC_G_PARM, &parm) == 0 && parm.parm.capture.timeperframe.numerator > 0) {
    fps_ = static_cast<double>(parm.parm.capture.timeperframe.denominator) /
           parm.parm.capture.timeperframe.numerator;
  }
  // A field is a picture of its own: twice the rate of frames.
  const double pictures_per_s = one_field_per_buffer(field_) ? 2 * fps_ : fps_;
  timeout_ms_ = 2000;
  if (pictures_per_s > 0) {
    timeout_ms_ = std::max(2000, static_cast<int>(std::ceil(3000.0 / pictures_per_s)));
  }
  if (options.timeout_ms > 0) timeout_ms_ = options.timeout_ms;
}

void V4l2Source::start_streaming(const V4l2Options& options) {
  v4l2_requestbuffers req{};
  req.count = static_cast<uint32_t>(std::max(2, options.buffers));
  req.type = buf_type_;
  req.memory = V4L2_MEMORY_MMAP;
  if (xioctl(fd_, VIDIOC_REQBUFS, &req) < 0) {
    const int e = errno;
    fail(CameraFault::kFailed, e == EINVAL ? std::string("does not support mmap streaming")
                                           : "VIDIOC_REQBUFS: " + errno_text(e));
  }
  // With one buffer the driver would have nowhere to write while we convert.
  if (req.count < 2) {
    fail(CameraFault::kFailed, "driver granted only " + std::to_string(req.count) + " buffer");
  }
  buffers_.resize(req.count);
  for (uint32_t i = 0; i < req.count; ++i) {
    MmapBuffer q(buf_type_, multiplanar_, num_planes_, i);
    const v4l2_buffer& b = q.buffer;
    const v4l2_plane* planes = q.planes;
    if (xioctl(fd_, VIDIOC_QUERYBUF, &q.buffer) < 0) {
      fail(CameraFault::kFailed, "VIDIOC_QUERYBUF: " + errno_text(errno));
    }
    for (uint32_t p = 0; p < num_planes_; ++p) {
      const size_t length = multiplanar_ ? planes[p].length : b.length;
      const off_t offset = multiplanar_ ? planes[p].m.mem_offset : b.m.offset;
      void* data = ::mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, offset);
      if (data == MAP_FAILED) {
        fail(CameraFault::kFailed, "mmap of buffer " + std::to_string(i) + " plane " +
                                       std::to_string(p) + ": " + errno_text(errno));
      }
      buffers_[i].data[p] = data;
      buffers_[i].length[p] = length;
    }
    // The timestamp flags are the same for every buffer; QUERYBUF already tells them.
    monotonic_ = (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
    start_of_exposure_ = (b.flags & V4L2_BUF_FLAG_TSTAMP_SRC_MASK) == V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
  }
  for (uint32_t i = 0; i < req.count; ++i) requeue(i);
  v4l2_buf_type type = static_cast<v4l2_buf_type>(buf_type_);
  if (xioctl(fd_, VIDIOC_STREAMON, &type) < 0) {
    fail(CameraFault::kFailed, "VIDIOC_STREAMON: " + errno_text(errno));
  }
  streaming_ = true;
}

V4l2Source::~V4l2Source() {
  close_device();
}

void V4l2Source::close_device() noexcept {
  if (fd_ < 0) return;
  controls_.reset();
  if (streaming_) {
    v4l2_buf_type type = static_cast<v4l2_buf_type>(buf_type_);
    (void)xioctl(fd_, VIDIOC_STREAMOFF, &type);
    streaming_ = false;
  }
  for (Buffer& b : buffers_) {
    for (size_t p = 0; p < b.data.size(); ++p) {
      if (b.data[p] != nullptr) ::munmap(b.data[p], b.length[p]);
    }
  }
  buffers_.clear();
  ::close(fd_);
  fd_ = -1;
}

CameraControls* V4l2Source::controls() {
  return controls_.get();
}

void V4l2Source::requeue(uint32_t index) {
  MmapBuffer b(buf_type_, multiplanar_, num_planes_, index);
  if (xioctl(fd_, VIDIOC_QBUF, &b.buffer) < 0) fail_streaming("VIDIOC_QBUF", errno);
}

void V4l2Source::fail_streaming(const std::string& during, int error) const {
  // A device node that is gone, or calls that say so, mean unplugged or unbound; anything
  // else while streaming (EIO, EPIPE) is the driver giving up on the stream.
  struct stat st {};
  if (is_gone_errno(error) || ::stat(device_.c_str(), &st) != 0) {
    fail(CameraFault::kDeviceGone, "device gone while streaming (" + during + ": " +
                                       errno_text(error) + "; unplugged or driver unbound?)");
  }
  fail(CameraFault::kFailed, "streaming error (" + during + ": " + errno_text(error) + ")");
}

bool V4l2Source::convert(const Filled& filled, Frame& out) const {
  const Buffer& buf = buffers_[filled.index];
  const LumaLayout& layout = *readable(pixel_format_);
  // Plane 0 holds the luma. In the multi-planar API its data may start past data_offset,
  // which bytesused includes; a raw-format driver that leaves bytesused at 0 fills it all.
  const size_t offset = multiplanar_ ? filled.data_offset[0] : 0;
  size_t used = filled.bytesused[0];
  if (used == 0 && !layout.jpeg) used = buf.length[0];
  used = std::min(used, buf.length[0]);
  if (used <= offset) return false;
  const uint8_t* data = static_cast<const uint8_t*>(buf.data[0]) + offset;
  const size_t n = used - offset;

  if (layout.jpeg) {
    try {
      out.gray = cv::imdecode(cv::Mat(1, static_cast<int>(n), CV_8UC1, const_cast<uint8_t*>(data)),
                              cv::IMREAD_GRAYSCALE);
    } catch (const cv::Exception&) {
      return false;
    }
    return !out.gray.empty() && out.gray.cols == width_ && out.gray.rows == height_;
  }

  const bool one_field = one_field_per_buffer(field_);
  const int rows = one_field ? height_ / 2 : height_;
  const size_t need = static_cast<size_t>(bytes_per_line_) * (rows - 1) +
                      static_cast<size_t>(width_) * layout.bytes_per_pixel;
  if (n < need) return false;  // a short frame: the driver stopped mid-image

  // The luma of `count` rows starting at buffer row `first`, as one grey image.
  auto luma = [&](int first, int count) {
    const uint8_t* p = data + static_cast<size_t>(first) * bytes_per_line_;
    auto* src = const_cast<uint8_t*>(p);
    cv::Mat grey;
    if (layout.bytes_per_pixel == 1) {
      cv::Mat(count, width_, CV_8UC1, src, bytes_per_line_).copyTo(grey);
    } else {
      // YUYV is Y0 U Y1 V, UYVY U Y0 V Y1: as two-channel pixels, one channel is the luma.
      cv::extractChannel(cv::Mat(count, width_, CV_8UC2, src, bytes_per_line_), grey,
                         layout.offset);
    }
    return grey;
  };

  if (field_ == V4L2_FIELD_SEQ_TB || field_ == V4L2_FIELD_SEQ_BT) {
    // Both fields in one buffer, one after the other: the top field's lines are the
    // frame's even rows, whichever is stored (and was exposed) first.
    const int half = height_ / 2;
    const bool top_first = field_ == V4L2_FIELD_SEQ_TB;
    const cv::Mat first = luma(0, half), second = luma(half, height_ - half);
    const cv::Mat& top = top_first ? first : second;
    const cv::Mat& bottom = top_first ? second : first;
    out.gray.create(height_, width_, CV_8UC1);
    for (int r = 0; r < height_; ++r) {
      const cv::Mat& field = (r % 2 == 0) ? top : bottom;
      const int fr = std::min(r / 2, field.rows - 1);
      field.row(fr).copyTo(out.gray.row(r));
    }
    return true;
  }
  if (one_field) {
    // One field: its lines go on their own rows (even for the top field, odd for the
    // bottom one) and each row between is the mean of its neighbours, so the picture
    // keeps the frame's geometry and the calibration holds.
    uint32_t parity = 0;  // 0: top field, 1: bottom
    if (field_ == V4L2_FIELD_BOTTOM ||
        (field_ == V4L2_FIELD_ALTERNATE && filled.field == V4L2_FIELD_BOTTOM)) {
      parity = 1;
    }
    const cv::Mat field = luma(0, rows);
    out.gray.create(height_, width_, CV_8UC1);
    for (int k = 0; k < rows; ++k) field.row(k).copyTo(out.gray.row(2 * k + parity));
    for (int r = 0; r < height_; ++r) {
      if (static_cast<uint32_t>(r % 2) == parity) continue;
      const int above = r - 1, below = r + 1;
      if (above < 0) {
        out.gray.row(below).copyTo(out.gray.row(r));
      } else if (below >= height_) {
        out.gray.row(above).copyTo(out.gray.row(r));
      } else {
        cv::addWeighted(out.gray.row(above), 0.5, out.gray.row(below), 0.5, 0.0, out.gray.row(r));
      }
    }
    return true;
  }
  out.gray = luma(0, height_);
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
      fail(CameraFault::kFailed, "poll: " + errno_text(errno));
    }
    if (r == 0) {
      fail(CameraFault::kNoFrames,
           "no frame from " + device_ + " in " + std::to_string(timeout_ms_) + " ms");
    }
    // POLLERR without POLLIN is an unplugged device or a queue the driver gave up on;
    // the DQBUF below says which.

    // Drain: everything already filled is older than what the driver fills next, so only
    // the last buffer dequeued is worth converting.
    bool have = false;
    Filled newest;
    int64_t dequeued_us = 0;
    for (;;) {
      MmapBuffer dq(buf_type_, multiplanar_, num_planes_);
      const v4l2_buffer& b = dq.buffer;
      const v4l2_plane* planes = dq.planes;
      if (xioctl(fd_, VIDIOC_DQBUF, &dq.buffer) < 0) {
        const int e = errno;
        if (e == EAGAIN) break;
        fail_streaming("VIDIOC_DQBUF", e);
      }
      if (b.index >= buffers_.size()) {
        fail(CameraFault::kFailed, "driver returned unknown buffer " + std::to_string(b.index));
      }
      if (b.flags & V4L2_BUF_FLAG_ERROR) {
        ++corrupt_;
        requeue(b.index);
        continue;
      }
      if (have) {
        ++stale_;
        requeue(newest.index);
      }
      newest = Filled{};
      newest.index = b.index;
      newest.flags = b.flags;
      newest.field = b.field;
      newest.timestamp = b.timestamp;
      for (uint32_t i = 0; i < num_planes_; ++i) {
        newest.bytesused[i] = multiplanar_ ? planes[i].bytesused : b.bytesused;
        newest.data_offset[i] = multiplanar_ ? planes[i].data_offset : 0;
      }
      have = true;
      dequeued_us = monotonic_us();
    }
    if (!have) {
      if (p.revents & (POLLERR | POLLHUP)) {
        // Nothing to dequeue and an error flagged: ask once more to learn which error.
        MmapBuffer dq(buf_type_, multiplanar_, num_planes_);
        if (xioctl(fd_, VIDIOC_DQBUF, &dq.buffer) < 0) {
          fail_streaming(errno == EAGAIN ? "poll" : "VIDIOC_DQBUF", errno == EAGAIN ? EIO : errno);
        }
        requeue(dq.buffer.index);
      }
      continue;  // woken for a buffer that was flagged bad, or spuriously
    }

    Frame f;
    const bool ok = convert(newest, f);
    requeue(newest.index);  // the frame owns a copy, so the driver can refill at once
    if (!ok) {
      ++corrupt_;
      continue;
    }
    if (monotonic_) {
      f.t_capture_us =
          int64_t{newest.timestamp.tv_sec} * 1000000 + int64_t{newest.timestamp.tv_usec};
      // Stamped when the exposure started: the frame was complete about one interval later.
      if (start_of_exposure_ && fps_ > 0) f.t_capture_us += static_cast<int64_t>(1e6 / fps_);
      // A frame is never finished after it was dequeued; some drivers stamp the expected
      // end of a frame they fill ahead (vivid does), which would shorten the latency.
      f.t_capture_us = std::min(f.t_capture_us, dequeued_us);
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
  if (fps_ > 0 && requested_fps_ > 0 && std::abs(fps_ - requested_fps_) > 0.01) {
    std::snprintf(fps, sizeof fps, "%g", requested_fps_);
    d += std::string(" (asked ") + fps + " fps)";
  }
  if (field_ != V4L2_FIELD_NONE) d += std::string(", ") + field_text(field_);
  if (multiplanar_) d += ", multi-planar";
  if (!monotonic_) d += ", no driver timestamps (dequeue time used)";
  if (!card_.empty()) d += " \"" + card_ + "\"";
  return d;
}

}  // namespace ostd::capture
