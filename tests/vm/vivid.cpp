#include "tests/vm/vivid.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <vector>

#include "daemon/capture/v4l2_ioctl.hpp"

namespace ostd::vm {
namespace {

using capture::xioctl;

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what + ": " + std::strerror(errno));
}

void set_dv_timings(int fd, const std::string& path, int width, int height) {
  for (uint32_t i = 0; i < 128; ++i) {
    v4l2_enum_dv_timings e{};
    e.index = i;
    if (xioctl(fd, VIDIOC_ENUM_DV_TIMINGS, &e) < 0) break;
    const v4l2_bt_timings& bt = e.timings.bt;
    if (static_cast<int>(bt.width) == width && static_cast<int>(bt.height) == height &&
        !bt.interlaced) {
      if (xioctl(fd, VIDIOC_S_DV_TIMINGS, &e.timings) < 0) fail(path, "VIDIOC_S_DV_TIMINGS");
      return;
    }
  }
  throw std::runtime_error(path + ": no progressive DV timings of " + std::to_string(width) + "x" +
                           std::to_string(height));
}

// The index of the input or output whose name starts with `prefix` ("HDMI").
uint32_t find_io(int fd, const std::string& path, bool output, const std::string& prefix) {
  for (uint32_t i = 0; i < 32; ++i) {
    char name[32] = {};
    if (output) {
      v4l2_output o{};
      o.index = i;
      if (xioctl(fd, VIDIOC_ENUMOUTPUT, &o) < 0) break;
      std::memcpy(name, o.name, sizeof name - 1);
    } else {
      v4l2_input in{};
      in.index = i;
      if (xioctl(fd, VIDIOC_ENUMINPUT, &in) < 0) break;
      std::memcpy(name, in.name, sizeof name - 1);
    }
    if (std::string(name).starts_with(prefix)) return i;
  }
  throw std::runtime_error(path + ": no " + (output ? "output" : "input") + " named " + prefix);
}

}  // namespace

std::optional<VividNodes> find_vivid(int instance) {
  char bus[32];
  std::snprintf(bus, sizeof bus, "platform:vivid-%03d", instance);
  VividNodes nodes;
  std::vector<std::string> paths;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator("/dev", ec)) {
    if (e.path().filename().string().starts_with("video")) paths.push_back(e.path().string());
  }
  std::sort(paths.begin(), paths.end());
  for (const std::string& path : paths) {
    const int fd = ::open(path.c_str(), O_RDWR | O_CLOEXEC);
    if (fd < 0) continue;
    v4l2_capability cap{};
    const bool ok = xioctl(fd, VIDIOC_QUERYCAP, &cap) == 0;
    ::close(fd);
    if (!ok || std::string(reinterpret_cast<char*>(cap.driver)) != "vivid" ||
        std::string(reinterpret_cast<char*>(cap.bus_info)) != bus) {
      continue;
    }
    const uint32_t caps = cap.device_caps;
    if (caps & (V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_VIDEO_CAPTURE_MPLANE)) nodes.capture = path;
    if (caps & (V4L2_CAP_VIDEO_OUTPUT | V4L2_CAP_VIDEO_OUTPUT_MPLANE)) nodes.output = path;
    nodes.multiplanar =
        (caps & (V4L2_CAP_VIDEO_CAPTURE_MPLANE | V4L2_CAP_VIDEO_OUTPUT_MPLANE)) != 0;
  }
  if (nodes.capture.empty() || nodes.output.empty()) return std::nullopt;
  return nodes;
}

V4l2Node::V4l2Node(const std::string& path) : path_(path) {
  fd_ = ::open(path.c_str(), O_RDWR | O_CLOEXEC);
  if (fd_ < 0) fail(path, "open");
}

V4l2Node::~V4l2Node() {
  if (fd_ >= 0) ::close(fd_);
}

uint32_t V4l2Node::control_id(const std::string& name) const {
  v4l2_query_ext_ctrl q{};
  q.id = V4L2_CTRL_FLAG_NEXT_CTRL | V4L2_CTRL_FLAG_NEXT_COMPOUND;
  while (xioctl(fd_, VIDIOC_QUERY_EXT_CTRL, &q) == 0) {
    if (name == q.name) return q.id;
    q.id |= V4L2_CTRL_FLAG_NEXT_CTRL | V4L2_CTRL_FLAG_NEXT_COMPOUND;
  }
  throw std::runtime_error(path_ + ": no control named \"" + name + "\"");
}

int32_t V4l2Node::get_control(const std::string& name) const {
  v4l2_control c{};
  c.id = control_id(name);
  if (xioctl(fd_, VIDIOC_G_CTRL, &c) < 0) fail(path_, "VIDIOC_G_CTRL " + name);
  return c.value;
}

void V4l2Node::set_control(const std::string& name, int32_t value) const {
  v4l2_control c{};
  c.id = control_id(name);
  c.value = value;
  if (xioctl(fd_, VIDIOC_S_CTRL, &c) < 0) fail(path_, "VIDIOC_S_CTRL " + name);
}

int32_t V4l2Node::menu_index(const std::string& control, const std::string& item) const {
  const uint32_t id = control_id(control);
  for (uint32_t i = 0; i < 64; ++i) {
    v4l2_querymenu m{};
    m.id = id;
    m.index = i;
    if (xioctl(fd_, VIDIOC_QUERYMENU, &m) < 0) continue;
    if (item == reinterpret_cast<const char*>(m.name)) return static_cast<int32_t>(i);
  }
  throw std::runtime_error(path_ + ": control \"" + control + "\" has no item \"" + item + "\"");
}

void loop_hdmi(const VividNodes& nodes, int instance, int width, int height) {
  const V4l2Node out(nodes.output);
  uint32_t output = find_io(out.fd(), out.path(), true, "HDMI");
  if (xioctl(out.fd(), VIDIOC_S_OUTPUT, &output) < 0) fail(out.path(), "VIDIOC_S_OUTPUT");
  set_dv_timings(out.fd(), out.path(), width, height);

  const V4l2Node cap(nodes.capture);
  uint32_t input = find_io(cap.fd(), cap.path(), false, "HDMI");
  if (xioctl(cap.fd(), VIDIOC_S_INPUT, &input) < 0) fail(cap.path(), "VIDIOC_S_INPUT");
  set_dv_timings(cap.fd(), cap.path(), width, height);
  char self[32];
  std::snprintf(self, sizeof self, "%03d-0", instance);
  const std::string connect = "HDMI " + std::string(self) + " Is Connected To";
  cap.set_control(connect, cap.menu_index(connect, "Output HDMI " + std::string(self)));
  cap.set_control("OSD Text Mode", cap.menu_index("OSD Text Mode", "None"));
}

LoopWriter::LoopWriter(const VividNodes& nodes, int width, int height, int buffers)
    : nodes_(nodes),
      width_(width),
      height_(height),
      picture_(height, width, CV_8UC1, cv::Scalar(0)) {
  fd_ = ::open(nodes.output.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) fail(nodes.output, "open");
  type_ = nodes.multiplanar ? V4L2_BUF_TYPE_VIDEO_OUTPUT_MPLANE : V4L2_BUF_TYPE_VIDEO_OUTPUT;
  v4l2_format f{};
  f.type = type_;
  if (nodes.multiplanar) {
    f.fmt.pix_mp.width = static_cast<uint32_t>(width);
    f.fmt.pix_mp.height = static_cast<uint32_t>(height);
    f.fmt.pix_mp.pixelformat = V4L2_PIX_FMT_YUYV;
    f.fmt.pix_mp.field = V4L2_FIELD_NONE;
    f.fmt.pix_mp.num_planes = 1;
  } else {
    f.fmt.pix.width = static_cast<uint32_t>(width);
    f.fmt.pix.height = static_cast<uint32_t>(height);
    f.fmt.pix.pixelformat = V4L2_PIX_FMT_YUYV;
    f.fmt.pix.field = V4L2_FIELD_NONE;
  }
  if (xioctl(fd_, VIDIOC_S_FMT, &f) < 0) fail(nodes.output, "VIDIOC_S_FMT output");
  bytes_per_line_ =
      nodes.multiplanar ? f.fmt.pix_mp.plane_fmt[0].bytesperline : f.fmt.pix.bytesperline;

  v4l2_requestbuffers req{};
  req.count = static_cast<uint32_t>(buffers);
  req.type = type_;
  req.memory = V4L2_MEMORY_MMAP;
  if (xioctl(fd_, VIDIOC_REQBUFS, &req) < 0) fail(nodes.output, "VIDIOC_REQBUFS output");
  for (uint32_t i = 0; i < req.count; ++i) {
    capture::MmapBuffer q(type_, nodes.multiplanar, 1, i);
    if (xioctl(fd_, VIDIOC_QUERYBUF, &q.buffer) < 0) fail(nodes.output, "VIDIOC_QUERYBUF output");
    const size_t length = nodes.multiplanar ? q.planes[0].length : q.buffer.length;
    const off_t offset = nodes.multiplanar ? q.planes[0].m.mem_offset : q.buffer.m.offset;
    void* p = ::mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, offset);
    if (p == MAP_FAILED) fail(nodes.output, "mmap output");
    buffers_.push_back({p, length});
  }
  thread_ = std::thread([this] { run(); });
}

LoopWriter::~LoopWriter() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  v4l2_buf_type type = static_cast<v4l2_buf_type>(type_);
  (void)xioctl(fd_, VIDIOC_STREAMOFF, &type);
  for (const Mapped& m : buffers_) ::munmap(m.data, m.length);
  ::close(fd_);
}

void LoopWriter::render_with(std::function<cv::Mat()> scene) {
  std::lock_guard<std::mutex> lock(mutex_);
  scene_ = std::move(scene);
}

void LoopWriter::show(const cv::Mat& gray) {
  std::lock_guard<std::mutex> lock(mutex_);
  gray.copyTo(picture_);
}

std::string LoopWriter::error() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return error_;
}

void LoopWriter::run() {
  auto queue = [&](uint32_t index) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (scene_) picture_ = scene_();
      auto* dst = static_cast<uint8_t*>(buffers_[index].data);
      for (int y = 0; y < height_; ++y) {
        uint8_t* row = dst + static_cast<size_t>(y) * bytes_per_line_;
        const uint8_t* src = picture_.ptr<uint8_t>(y);
        for (int x = 0; x < width_; ++x) {
          row[2 * x] = src[x];
          row[2 * x + 1] = 128;  // U or V: no colour
        }
      }
    }
    capture::MmapBuffer b(type_, nodes_.multiplanar, 1, index);
    b.buffer.field = V4L2_FIELD_NONE;
    const auto used = static_cast<uint32_t>(buffers_[index].length);
    (nodes_.multiplanar ? b.planes[0].bytesused : b.buffer.bytesused) = used;
    return xioctl(fd_, VIDIOC_QBUF, &b.buffer) == 0;
  };
  auto stopped = [&](const std::string& what) {
    std::lock_guard<std::mutex> lock(mutex_);
    error_ = nodes_.output + ": " + what + ": " + std::strerror(errno);
  };
  for (uint32_t i = 0; i < buffers_.size(); ++i) {
    if (!queue(i)) return stopped("VIDIOC_QBUF");
  }
  v4l2_buf_type type = static_cast<v4l2_buf_type>(type_);
  if (xioctl(fd_, VIDIOC_STREAMON, &type) < 0) return stopped("VIDIOC_STREAMON");
  while (!stop_) {
    pollfd p{fd_, POLLOUT, 0};
    if (::poll(&p, 1, 100) <= 0) continue;
    capture::MmapBuffer b(type_, nodes_.multiplanar, 1);
    if (xioctl(fd_, VIDIOC_DQBUF, &b.buffer) < 0) {
      if (errno == EAGAIN) continue;
      return stopped("VIDIOC_DQBUF");
    }
    ++written_;
    if (!queue(b.buffer.index)) return stopped("VIDIOC_QBUF");
  }
}

}  // namespace ostd::vm
