#include "daemon/capture/libcamera_source.hpp"

#include <linux/dma-buf.h>
#include <sys/ioctl.h>
#include <sys/mman.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <deque>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <new>
#include <utility>

#include <libcamera/libcamera.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/capture/libcamera_controls.hpp"
#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"

namespace ostd::capture {
namespace {

namespace lc = libcamera;

// How the luma of a format is read: a plane of its own, one channel of interleaved
// 4:2:2, or computed from RGB. libcamera names formats by their DRM fourcc, so its
// RGB888 is stored B, G, R in memory and its BGR888 R, G, B.
enum class Luma { kPlane, kYuyv, kUyvy, kBgrBytes, kRgbBytes };

struct Format {
  const char* config_name;  // camera.pixel_format
  lc::PixelFormat format;
  Luma luma;
};
const std::array<Format, 7> kFormats = {{
    {"YUYV", lc::formats::YUYV, Luma::kYuyv},
    {"UYVY", lc::formats::UYVY, Luma::kUyvy},
    {"GREY", lc::formats::R8, Luma::kPlane},
    {"NV12", lc::formats::NV12, Luma::kPlane},
    {"YU12", lc::formats::YUV420, Luma::kPlane},
    {"RGB888", lc::formats::RGB888, Luma::kBgrBytes},
    {"BGR888", lc::formats::BGR888, Luma::kRgbBytes},
}};
constexpr const char* kConfigFormats = "YUYV, UYVY, GREY, NV12, YU12, RGB888 or BGR888";

const Format* format_named(const std::string& name) {
  for (const Format& f : kFormats)
    if (name == f.config_name) return &f;
  return nullptr;
}
const Format* format_of(const lc::PixelFormat& pf) {
  for (const Format& f : kFormats)
    if (pf == f.format) return &f;
  return nullptr;
}

int bytes_per_pixel(Luma l) {
  switch (l) {
    case Luma::kPlane:
      return 1;
    case Luma::kYuyv:
    case Luma::kUyvy:
      return 2;
    case Luma::kBgrBytes:
    case Luma::kRgbBytes:
      return 3;
  }
  return 1;
}

std::string list_text(const std::vector<std::string>& items, size_t max_items) {
  std::string s;
  for (size_t i = 0; i < items.size() && i < max_items; ++i) s += (i ? ", " : "") + items[i];
  if (items.size() > max_items) s += " and " + std::to_string(items.size() - max_items) + " more";
  return s;
}

// "BGR888, RGB888" with the formats ostd reads first (in config names), then the others.
std::string offered_formats(const lc::StreamFormats& formats) {
  std::vector<std::string> ours, others;
  for (const lc::PixelFormat& pf : formats.pixelformats()) {
    const Format* f = format_of(pf);
    if (f != nullptr) {
      ours.emplace_back(f->config_name);
    } else {
      others.push_back(pf.toString());
    }
  }
  if (ours.empty() && others.empty()) return "no formats at all";
  std::string s = ours.empty() ? "none that ostd reads" : list_text(ours, ours.size());
  if (!others.empty()) s += " (and, not read by ostd, " + list_text(others, 8) + ")";
  return s;
}

std::string offered_sizes(const lc::StreamFormats& formats, const lc::PixelFormat& pf) {
  std::vector<std::string> sizes;
  for (const lc::Size& s : formats.sizes(pf)) sizes.push_back(s.toString());
  if (!sizes.empty()) return list_text(sizes, 16);
  const lc::SizeRange r = formats.range(pf);
  return "sizes from " + r.min.toString() + " to " + r.max.toString();
}

std::mutex manager_mutex;
// Set when a camera had to be abandoned (see Impl::close): its CameraManager lives on, and
// libcamera allows no second one in the process.
bool manager_abandoned = false;

// One CameraManager per process (libcamera allows no second), shared by the sources open
// at a time and made again when none is: a new one enumerates the cameras afresh, which
// is what reopening a camera that stalled needs.
std::shared_ptr<lc::CameraManager> camera_manager() {
  static std::weak_ptr<lc::CameraManager> current;
  const std::lock_guard lock(manager_mutex);
  if (manager_abandoned) {
    // The abandoned manager still watches udev: when the camera comes back it registers
    // it a second time and aborts the process. Exit first, for systemd to start ostd
    // afresh, which then opens the camera as at boot.
    std::cerr << "ostd: libcamera: a camera whose device went away while streaming cannot be "
                 "released in a running process (libcamera 0.3 aborts on it); exiting for "
                 "systemd to restart ostd"
              << std::endl;
    std::_Exit(EXIT_FAILURE);
  }
  if (std::shared_ptr<lc::CameraManager> m = current.lock()) return m;
  auto m = std::make_shared<lc::CameraManager>();
  if (const int r = m->start(); r < 0) {
    throw CameraError(
        CameraFault::kFailed,
        std::string("libcamera: cannot start its camera manager: ") + std::strerror(-r));
  }
  current = m;
  return m;
}

// How often a wait for a frame looks whether the camera's device went away.
constexpr std::chrono::milliseconds kGoneCheck{250};

int64_t clock_us(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
}

// Whether a device node this process holds open (libcamera's video, media and sub-device
// nodes) has been removed: the kernel shows such a descriptor's link as "... (deleted)".
// libcamera reports removal only for pipelines that support hot-plugging (UVC), so a CSI
// or vimc camera whose driver went away is seen here, once it stopped delivering.
bool a_device_node_went_away() {
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator("/proc/self/fd", ec)) {
    std::error_code link_ec;
    const std::string target = std::filesystem::read_symlink(entry.path(), link_ec).string();
    if (link_ec || !target.ends_with(" (deleted)")) continue;
    if (target.starts_with("/dev/video") || target.starts_with("/dev/media") ||
        target.starts_with("/dev/v4l-subdev")) {
      return true;
    }
  }
  return false;
}

std::string errno_text(int negative_errno) {
  return std::strerror(-negative_errno);
}

}  // namespace

LibcameraCamera parse_libcamera_camera(std::string_view rest) {
  if (rest.empty()) return size_t{0};
  if (std::all_of(rest.begin(), rest.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    if (rest.size() > 6) {
      throw Error("libcamera:" + std::string(rest) + ": camera index " + std::string(rest) +
                  " is too large; give a camera's index (0, 1, ...) or its libcamera id");
    }
    return static_cast<size_t>(std::stoul(std::string(rest)));
  }
  return std::string(rest);
}

size_t choose_libcamera_camera(const LibcameraCamera& wanted, const std::vector<std::string>& ids) {
  if (const auto* index = std::get_if<size_t>(&wanted); index != nullptr && *index < ids.size()) {
    return *index;
  }
  if (const auto* id = std::get_if<std::string>(&wanted)) {
    const auto it = std::find(ids.begin(), ids.end(), *id);
    if (it != ids.end()) return static_cast<size_t>(it - ids.begin());
  }
  const std::string asked = std::holds_alternative<size_t>(wanted)
                                ? "camera " + std::to_string(std::get<size_t>(wanted))
                                : "camera \"" + std::get<std::string>(wanted) + "\"";
  std::string there;
  if (ids.empty()) {
    there =
        "libcamera lists no camera (none connected, its driver not loaded, or libcamera "
        "has no pipeline handler for it)";
  } else {
    there = "libcamera lists " + std::to_string(ids.size()) + ":";
    for (size_t i = 0; i < ids.size(); ++i) {
      there += (i ? ", " : " ") + std::to_string(i) + " \"" + ids[i] + "\"";
    }
  }
  throw CameraError(CameraFault::kDeviceGone, "libcamera: no " + asked + "; " + there);
}

struct LibcameraSource::Impl {
  struct Mapping {
    void* base = nullptr;
    size_t length = 0;
    const uint8_t* data = nullptr;  // plane 0 within base
    size_t plane_length = 0;
    int fd = -1;
  };

  std::shared_ptr<lc::CameraManager> manager;
  std::shared_ptr<lc::Camera> camera;
  bool acquired = false;
  bool started = false;
  std::unique_ptr<lc::CameraConfiguration> config;
  lc::Stream* stream = nullptr;
  std::unique_ptr<lc::FrameBufferAllocator> allocator;
  std::vector<std::unique_ptr<lc::Request>> requests;
  std::vector<Mapping> maps;  // by request cookie
  std::unique_ptr<LibcameraControls> controls;
  lc::ControlList pending;  // to go with the next request queued

  std::string id;
  std::string name;  // "libcamera:" + id, for messages
  const Format* format = nullptr;
  int width = 0, height = 0, stride = 0;
  unsigned int buffer_count = 0;
  double requested_fps = 0;
  double frame_us = 0;  // set through FrameDurationLimits; 0 when the camera has none
  int timeout_ms = 2000;

  // Written by libcamera's thread (requestCompleted, disconnected), read by next().
  std::mutex mutex;
  std::condition_variable wake;
  std::deque<lc::Request*> done;
  std::vector<int64_t> completed_us;  // CLOCK_MONOTONIC, by cookie
  bool disconnected = false;
  bool stalled = false;  // the last next() ended in kNoFrames

  uint64_t sequence = 0;
  uint64_t stale = 0;
  uint64_t corrupt = 0;
  bool sensor_timestamps = true;
  std::vector<std::string> last_metadata;

  [[noreturn]] void fail(CameraFault fault, const std::string& what) const {
    throw CameraError(fault, name + ": " + what);
  }

  void on_completed(lc::Request* request) {
    const int64_t now = monotonic_us();
    {
      const std::lock_guard lock(mutex);
      if (request->cookie() < completed_us.size()) completed_us[request->cookie()] = now;
      done.push_back(request);
    }
    wake.notify_all();
  }

  void on_disconnected() {
    {
      const std::lock_guard lock(mutex);
      disconnected = true;
    }
    wake.notify_all();
  }

  void recycle(lc::Request* request) {
    request->reuse(lc::Request::ReuseBuffers);
    if (!pending.empty()) {
      request->controls().merge(pending, lc::ControlList::MergePolicy::OverwriteExisting);
      pending.clear();
    }
    if (const int r = camera->queueRequest(request); r < 0) {
      if (r == -ENODEV)
        fail(CameraFault::kDeviceGone, "camera gone (queueRequest: " + errno_text(r) + ")");
      fail(CameraFault::kFailed, "queueRequest: " + errno_text(r));
    }
  }

  void open(std::string_view wanted_text, const config::CameraConfig& cam,
            const LibcameraOptions& options);
  void configure(const config::CameraConfig& cam, const LibcameraOptions& options);
  void start();
  bool convert(lc::Request* request, Frame& out);
  void abandon() noexcept;
  int64_t capture_time_us(lc::Request* request);
  void close() noexcept;
};

void LibcameraSource::Impl::open(std::string_view wanted_text, const config::CameraConfig& cam,
                                 const LibcameraOptions& options) {
  // Until the camera is found, messages name it as asked (the empty URI as its index 0).
  name = "libcamera:" + (wanted_text.empty() ? std::string("0") : std::string(wanted_text));
  const LibcameraCamera wanted = parse_libcamera_camera(wanted_text);
  format = format_named(cam.pixel_format);
  if (format == nullptr) {
    fail(CameraFault::kWrongFormat, "pixel_format \"" + cam.pixel_format +
                                        "\" is not one ostd reads through libcamera; expected " +
                                        kConfigFormats);
  }
  if (cam.width <= 0 || cam.height <= 0) {
    fail(CameraFault::kWrongFormat, "camera width and height must be positive");
  }

  manager = camera_manager();
  std::vector<std::shared_ptr<lc::Camera>> cameras = manager->cameras();
  std::vector<std::string> ids;
  ids.reserve(cameras.size());
  for (const std::shared_ptr<lc::Camera>& c : cameras) ids.push_back(c->id());
  camera = cameras[choose_libcamera_camera(wanted, ids)];
  id = camera->id();
  name = "libcamera:" + id;

  if (const int r = camera->acquire(); r < 0) {
    fail(CameraFault::kFailed, "cannot acquire the camera: " + errno_text(r) +
                                   (r == -EBUSY ? " (another program is using it)" : ""));
  }
  acquired = true;
  camera->requestCompleted.connect(this, [this](lc::Request* r) { on_completed(r); });
  camera->disconnected.connect(this, [this] { on_disconnected(); });
  configure(cam, options);
}

void LibcameraSource::Impl::configure(const config::CameraConfig& cam,
                                      const LibcameraOptions& options) {
  // The viewfinder role: processed pictures (YUV or RGB out of the ISP), not raw Bayer.
  config = camera->generateConfiguration({lc::StreamRole::Viewfinder});
  if (!config || config->size() != 1) {
    fail(CameraFault::kFailed, "the camera offers no viewfinder stream");
  }
  lc::StreamConfiguration& sc = config->at(0);
  const lc::StreamFormats offered = sc.formats();
  const std::vector<lc::PixelFormat> listed = offered.pixelformats();
  if (std::find(listed.begin(), listed.end(), format->format) == listed.end()) {
    fail(CameraFault::kWrongFormat, "does not offer pixel_format " + cam.pixel_format +
                                        "; it offers " + offered_formats(offered) +
                                        " (camera.pixel_format may be " + kConfigFormats + ")");
  }
  const lc::Size asked(static_cast<unsigned>(cam.width), static_cast<unsigned>(cam.height));
  sc.pixelFormat = format->format;
  sc.size = asked;
  sc.bufferCount = static_cast<unsigned>(std::max(2, options.buffers));
  const lc::CameraConfiguration::Status status = config->validate();
  if (status == lc::CameraConfiguration::Invalid) {
    fail(CameraFault::kWrongFormat, "libcamera refuses " + asked.toString() + " " +
                                        cam.pixel_format + " as invalid; it offers " +
                                        offered_sizes(offered, format->format));
  }
  // Adjusted: a changed buffer count is fine, a changed picture is not, because the
  // camera's calibration belongs to one size.
  if (sc.pixelFormat != format->format || sc.size != asked) {
    fail(CameraFault::kWrongFormat,
         "does not offer " + asked.toString() + " " + cam.pixel_format +
             " (libcamera adjusted it to " + sc.size.toString() + " " + sc.pixelFormat.toString() +
             "); it offers " + offered_sizes(offered, format->format) +
             "; set camera.width and camera.height to a size it offers, and calibrate the camera "
             "at that size");
  }
  if (const int r = camera->configure(config.get()); r < 0) {
    fail(CameraFault::kFailed, "cannot configure " + sc.toString() + ": " + errno_text(r));
  }
  stream = sc.stream();
  width = static_cast<int>(sc.size.width);
  height = static_cast<int>(sc.size.height);
  stride = static_cast<int>(sc.stride);
  if (stride < width * bytes_per_pixel(format->luma))
    stride = width * bytes_per_pixel(format->luma);
  requested_fps = cam.fps;

  allocator = std::make_unique<lc::FrameBufferAllocator>(camera);
  if (const int r = allocator->allocate(stream); r < 0) {
    fail(CameraFault::kFailed, "cannot allocate buffers: " + errno_text(r));
  }
  const std::vector<std::unique_ptr<lc::FrameBuffer>>& buffers = allocator->buffers(stream);
  buffer_count = static_cast<unsigned>(buffers.size());
  completed_us.assign(buffers.size(), 0);
  for (size_t i = 0; i < buffers.size(); ++i) {
    std::unique_ptr<lc::Request> request = camera->createRequest(i);
    if (!request) fail(CameraFault::kFailed, "cannot create a request");
    if (const int r = request->addBuffer(stream, buffers[i].get()); r < 0) {
      fail(CameraFault::kFailed, "cannot add a buffer to a request: " + errno_text(r));
    }
    // The luma is in plane 0; map its dma-buf from the start, since its offset need not
    // be page-aligned.
    const lc::FrameBuffer::Plane& plane = buffers[i]->planes().at(0);
    Mapping m;
    m.fd = plane.fd.get();
    m.length = plane.offset + plane.length;
    m.base = ::mmap(nullptr, m.length, PROT_READ, MAP_SHARED, m.fd, 0);
    if (m.base == MAP_FAILED) {
      fail(CameraFault::kFailed,
           "mmap of buffer " + std::to_string(i) + ": " + std::strerror(errno));
    }
    m.data = static_cast<const uint8_t*>(m.base) + plane.offset;
    m.plane_length = plane.length;
    maps.push_back(m);
    requests.push_back(std::move(request));
  }
  timeout_ms = options.timeout_ms;
  if (timeout_ms <= 0) {
    timeout_ms = std::max(2000, static_cast<int>(3000.0 / std::max(cam.fps, 1.0)));
  }
  pending = lc::ControlList(camera->controls());
  controls = std::make_unique<LibcameraControls>(
      camera->controls(), name, [this](const lc::ControlList& list) {
        pending.merge(list, lc::ControlList::MergePolicy::OverwriteExisting);
      });
  start();
}

void LibcameraSource::Impl::start() {
  lc::ControlList initial(camera->controls());
  const lc::ControlInfoMap& info = camera->controls();
  if (requested_fps > 0 && info.find(&lc::controls::FrameDurationLimits) != info.end()) {
    const auto d = static_cast<int64_t>(1e6 / requested_fps);
    initial.set(lc::controls::FrameDurationLimits, lc::Span<const int64_t, 2>({d, d}));
    frame_us = static_cast<double>(d);
  }
  if (const int r = camera->start(&initial); r < 0) {
    fail(r == -ENODEV ? CameraFault::kDeviceGone : CameraFault::kFailed,
         "cannot start the camera: " + errno_text(r));
  }
  started = true;
  for (const std::unique_ptr<lc::Request>& request : requests) {
    if (const int r = camera->queueRequest(request.get()); r < 0) {
      fail(CameraFault::kFailed, "queueRequest: " + errno_text(r));
    }
  }
}

int64_t LibcameraSource::Impl::capture_time_us(lc::Request* request) {
  int64_t completed = 0;
  {
    const std::lock_guard lock(mutex);
    completed = completed_us[request->cookie()];
  }
  const lc::ControlList& md = request->metadata();
  const std::optional<int64_t> sensor_ns = md.get(lc::controls::SensorTimestamp);
  if (!sensor_ns) {
    sensor_timestamps = false;
    return completed;
  }
  // SensorTimestamp is the start of the exposure of the first line, in ns since boot;
  // the frame is complete about one frame duration later. Drivers stamp with
  // CLOCK_MONOTONIC (V4L2's clock); one whose stamps only fit CLOCK_BOOTTIME (the two
  // differ by the time spent in suspend) is moved onto CLOCK_MONOTONIC, one that fits
  // neither is not trusted.
  int64_t t = *sensor_ns / 1000;
  auto plausible = [&](int64_t v) { return v <= completed + 1000 && completed - v < 10'000'000; };
  if (!plausible(t)) {
    const int64_t boot_offset = clock_us(CLOCK_BOOTTIME) - clock_us(CLOCK_MONOTONIC);
    if (!plausible(t - boot_offset)) {
      sensor_timestamps = false;
      return completed;
    }
    t -= boot_offset;
  }
  sensor_timestamps = true;
  const std::optional<int64_t> duration_us = md.get(lc::controls::FrameDuration);
  if (duration_us && *duration_us > 0) {
    t += *duration_us;
  } else if (frame_us > 0) {
    t += static_cast<int64_t>(frame_us);
  }
  // Never later than libcamera handed the frame over.
  return std::min(t, completed);
}

bool LibcameraSource::Impl::convert(lc::Request* request, Frame& out) {
  const Mapping& m = maps.at(request->cookie());
  const lc::FrameBuffer* buffer = request->findBuffer(stream);
  if (buffer == nullptr) return false;
  const auto planes = buffer->metadata().planes();
  size_t used = planes.empty() ? 0 : planes[0].bytesused;
  if (used == 0) used = m.plane_length;
  used = std::min(used, m.plane_length);
  const int bpp = bytes_per_pixel(format->luma);
  const size_t need = static_cast<size_t>(stride) * (height - 1) + static_cast<size_t>(width) * bpp;
  if (used < need) return false;  // short: the pipeline stopped mid-picture

  // The CPU reads what the camera wrote through DMA: bracket the read for caches that
  // need it (a no-op where the exporter has nothing to do).
  dma_buf_sync sync{};
  sync.flags = DMA_BUF_SYNC_START | DMA_BUF_SYNC_READ;
  (void)::ioctl(m.fd, DMA_BUF_IOCTL_SYNC, &sync);
  auto* src = const_cast<uint8_t*>(m.data);
  switch (format->luma) {
    case Luma::kPlane:
      cv::Mat(height, width, CV_8UC1, src, stride).copyTo(out.gray);
      break;
    case Luma::kYuyv:
    case Luma::kUyvy:
      cv::extractChannel(cv::Mat(height, width, CV_8UC2, src, stride), out.gray,
                         format->luma == Luma::kYuyv ? 0 : 1);
      break;
    case Luma::kBgrBytes:
      cv::cvtColor(cv::Mat(height, width, CV_8UC3, src, stride), out.gray, cv::COLOR_BGR2GRAY);
      break;
    case Luma::kRgbBytes:
      cv::cvtColor(cv::Mat(height, width, CV_8UC3, src, stride), out.gray, cv::COLOR_RGB2GRAY);
      break;
  }
  sync.flags = DMA_BUF_SYNC_END | DMA_BUF_SYNC_READ;
  (void)::ioctl(m.fd, DMA_BUF_IOCTL_SYNC, &sync);
  return true;
}

// A running camera whose device went away, in a pipeline without hot-unplug, can be
// neither stopped (libcamera 0.3 asserts that its requests completed, which they never
// will) nor destroyed (its IPA's thread still runs: another assertion); either aborts the
// process. What libcamera holds of it is left alive, so that the loss is reported like
// any other (kDeviceGone, on the display and in the journal); the next attempt to open a
// camera ends the process for systemd to restart it (camera_manager()).
void LibcameraSource::Impl::abandon() noexcept {
  camera->requestCompleted.disconnect(this);
  camera->disconnected.disconnect(this);
  struct Abandoned {
    std::shared_ptr<lc::CameraManager> manager;
    std::shared_ptr<lc::Camera> camera;
    std::unique_ptr<lc::CameraConfiguration> config;
    std::unique_ptr<lc::FrameBufferAllocator> allocator;
    std::vector<std::unique_ptr<lc::Request>> requests;
  };
  {
    const std::lock_guard lock(manager_mutex);
    manager_abandoned = true;
  }
  try {
    // Never deleted, on purpose, not even at exit, where destroying it would abort as well.
    static auto* const graveyard = new std::vector<Abandoned>();
    graveyard->push_back(Abandoned{std::move(manager), std::move(camera), std::move(config),
                                   std::move(allocator), std::move(requests)});
  } catch (const std::bad_alloc&) {
    std::_Exit(EXIT_FAILURE);  // out of memory here: nothing to keep the camera in
  }
  for (const Mapping& m : maps) ::munmap(m.base, m.length);
  maps.clear();
  controls.reset();
  started = false;
  acquired = false;
}

void LibcameraSource::Impl::close() noexcept {
  if (!camera) return;
  if (started) {
    // A camera that libcamera reported disconnected (hot-pluggable: UVC) refuses stop()
    // by itself and is removed from the manager: it goes as any other. One whose device
    // nodes went away without that (CSI, vimc) cannot be stopped: see abandon().
    bool disconnected_now = false;
    {
      const std::lock_guard lock(mutex);
      disconnected_now = disconnected;
    }
    if (!disconnected_now && stalled && a_device_node_went_away()) {
      abandon();
      return;
    }
    (void)camera->stop();  // completes (cancels) every queued request
    started = false;
  }
  camera->requestCompleted.disconnect(this);
  camera->disconnected.disconnect(this);
  controls.reset();
  requests.clear();
  for (const Mapping& m : maps) ::munmap(m.base, m.length);
  maps.clear();
  allocator.reset();  // frees the buffers, which needs the camera still acquired
  if (acquired) {
    (void)camera->release();
    acquired = false;
  }
  config.reset();
  camera.reset();
  manager.reset();
}

LibcameraSource::LibcameraSource(std::string_view camera, const config::CameraConfig& cam,
                                 const LibcameraOptions& options)
    : impl_(std::make_unique<Impl>()) {
  try {
    impl_->open(camera, cam, options);
  } catch (...) {
    impl_->close();
    throw;
  }
}

LibcameraSource::~LibcameraSource() {
  impl_->close();
}

std::optional<Frame> LibcameraSource::next() {
  Impl& d = *impl_;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(d.timeout_ms);
  for (;;) {
    std::deque<lc::Request*> batch;
    {
      std::unique_lock lock(d.mutex);
      // In slices, so that a camera whose device went away is told from one that is
      // slow long before the timeout (libcamera itself reports only hot-pluggable ones).
      bool woke = false;
      for (;;) {
        const auto slice = std::min(deadline, std::chrono::steady_clock::now() + kGoneCheck);
        woke = d.wake.wait_until(lock, slice, [&] { return !d.done.empty() || d.disconnected; });
        if (woke || std::chrono::steady_clock::now() >= deadline) break;
        if (a_device_node_went_away()) {
          d.stalled = true;
          d.fail(CameraFault::kDeviceGone,
                 "camera gone: its device nodes were removed (driver unbound or unloaded?)");
        }
      }
      if (d.disconnected) {
        d.fail(CameraFault::kDeviceGone,
               "camera disconnected (unplugged, or its driver unbound or unloaded)");
      }
      if (!woke) {
        d.stalled = true;
        d.fail(CameraFault::kNoFrames, "no frame in " + std::to_string(d.timeout_ms) + " ms");
      }
      batch.swap(d.done);
    }
    // Drain: requests complete in order, so the last good one is the newest frame; the
    // others go straight back to the camera.
    lc::Request* newest = nullptr;
    for (lc::Request* request : batch) {
      if (request->status() == lc::Request::RequestCancelled) {
        d.fail(CameraFault::kFailed, "libcamera cancelled a request while streaming");
      }
      const lc::FrameBuffer* buffer = request->findBuffer(d.stream);
      if (buffer == nullptr || buffer->metadata().status != lc::FrameMetadata::FrameSuccess) {
        ++d.corrupt;
        d.recycle(request);
        continue;
      }
      if (newest != nullptr) {
        ++d.stale;
        d.recycle(newest);
      }
      newest = request;
    }
    if (newest == nullptr) continue;

    Frame f;
    const bool ok = d.convert(newest, f);
    f.t_capture_us = d.capture_time_us(newest);
    d.controls->update(newest->metadata());
    d.last_metadata.clear();
    const lc::ControlIdMap& ids = lc::controls::controls;
    for (const auto& [key, value] : newest->metadata()) {
      const auto it = ids.find(key);
      d.last_metadata.push_back((it != ids.end() ? it->second->name() : std::to_string(key)) + "=" +
                                value.toString());
    }
    d.recycle(newest);  // the frame owns a copy, so the camera can refill at once
    if (!ok) {
      ++d.corrupt;
      continue;
    }
    f.sequence = d.sequence++;
    return f;
  }
}

uint64_t LibcameraSource::dropped() const {
  return impl_->stale + impl_->corrupt;
}

uint64_t LibcameraSource::corrupt() const {
  return impl_->corrupt;
}

int LibcameraSource::timeout_ms() const {
  return impl_->timeout_ms;
}

bool LibcameraSource::sensor_timestamps() const {
  return impl_->sensor_timestamps;
}

const std::string& LibcameraSource::camera_id() const {
  return impl_->id;
}

size_t LibcameraSource::waiting() const {
  const std::lock_guard lock(impl_->mutex);
  return impl_->done.size();
}

std::vector<std::string> LibcameraSource::last_metadata() const {
  return impl_->last_metadata;
}

CameraControls* LibcameraSource::controls() {
  return impl_->controls.get();
}

void LibcameraSource::queue_controls(const lc::ControlList& controls) {
  impl_->pending.merge(controls, lc::ControlList::MergePolicy::OverwriteExisting);
}

std::string LibcameraSource::describe() const {
  const Impl& d = *impl_;
  char fps[32];
  std::string rate = "fps as the camera runs (no FrameDurationLimits)";
  if (d.frame_us > 0) {
    std::snprintf(fps, sizeof fps, "%g fps", 1e6 / d.frame_us);
    rate = fps;
  }
  std::string s = d.name + " " + std::to_string(d.width) + "x" + std::to_string(d.height) + " " +
                  (d.format ? d.format->config_name : "?") + " " + rate + ", " +
                  std::to_string(d.buffer_count) + " buffers";
  if (!d.sensor_timestamps) s += ", no usable SensorTimestamp (completion time used)";
  return s;
}

}  // namespace ostd::capture
