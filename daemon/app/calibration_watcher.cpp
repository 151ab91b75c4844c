#include "daemon/app/calibration_watcher.hpp"

#include <sys/inotify.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>
#include <utility>

#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"

namespace ostd::app {

namespace {

constexpr int64_t kPollPeriodUs = 500000;

bool same_camera_model(const model::Calibration& a, const model::Calibration& b) {
  const model::Intrinsics &ka = a.camera, &kb = b.camera;
  const model::Distortion &da = a.distortion, &db = b.distortion;
  return ka.fx == kb.fx && ka.fy == kb.fy && ka.cx == kb.cx && ka.cy == kb.cy &&
         ka.skew == kb.skew && da.k1 == db.k1 && da.k2 == db.k2 && da.p1 == db.p1 &&
         da.p2 == db.p2 && da.k3 == db.k3;
}

std::string size_text(int w, int h) {
  return std::to_string(w) + "×" + std::to_string(h);
}

}  // namespace

CalibrationWatcher::CalibrationWatcher(std::filesystem::path file)
    : file_(std::move(file)), name_(file_.filename().string()) {
  const std::filesystem::path dir = file_.parent_path().empty() ? "." : file_.parent_path();
  inotify_fd_ = ::inotify_init1(IN_NONBLOCK | IN_CLOEXEC);
  if (inotify_fd_ >= 0 &&
      ::inotify_add_watch(inotify_fd_, dir.c_str(), IN_CLOSE_WRITE | IN_MOVED_TO) < 0) {
    ::close(inotify_fd_);
    inotify_fd_ = -1;
  }
  if (inotify_fd_ < 0) fall_back_to_polling();
}

CalibrationWatcher::~CalibrationWatcher() {
  if (inotify_fd_ >= 0) ::close(inotify_fd_);
}

CalibrationWatcher::Identity CalibrationWatcher::identity() const {
  struct stat st {};
  Identity id;
  if (::stat(file_.c_str(), &st) != 0) return id;
  id.exists = true;
  id.device = st.st_dev;
  id.inode = st.st_ino;
  id.size = st.st_size;
  id.mtime_ns = static_cast<int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
  return id;
}

void CalibrationWatcher::fall_back_to_polling() {
  if (inotify_fd_ >= 0) ::close(inotify_fd_);
  inotify_fd_ = -1;
  last_ = identity();
  next_poll_us_ = monotonic_us() + kPollPeriodUs;
}

bool CalibrationWatcher::changed() {
  if (inotify_fd_ < 0) {
    const int64_t now = monotonic_us();
    if (now < next_poll_us_) return false;
    next_poll_us_ = now + kPollPeriodUs;
    const Identity id = identity();
    // A file that is missing for a moment is not a change to act on; its return is.
    if (id == last_ || !id.exists) {
      last_ = id;
      return false;
    }
    last_ = id;
    return true;
  }
  bool hit = false;
  bool lost_watch = false;
  alignas(struct inotify_event) char buf[4096];
  for (;;) {
    const ssize_t n = ::read(inotify_fd_, buf, sizeof buf);
    if (n <= 0) break;  // EAGAIN: nothing more queued
    for (ssize_t at = 0; at < n;) {
      const auto* event = reinterpret_cast<const struct inotify_event*>(buf + at);
      if ((event->mask & IN_Q_OVERFLOW) != 0) hit = true;      // events were lost: look anyway
      if ((event->mask & IN_IGNORED) != 0) lost_watch = true;  // the folder went away
      if (event->len > 0 && name_ == event->name) hit = true;
      at += static_cast<ssize_t>(sizeof(struct inotify_event) + event->len);
    }
  }
  // A folder that was removed or unmounted can come back as a new inode, which the old
  // watch would never see; polling its path does.
  if (lost_watch) fall_back_to_polling();
  return hit;
}

CalibrationReloader::CalibrationReloader(std::filesystem::path file,
                                         config::TrackingConfig tracking, std::ostream& log,
                                         std::vector<config::LayoutMarker> layout)
    : file_(std::move(file)),
      watcher_(file_),
      tracking_(std::move(tracking)),
      layout_(std::move(layout)),
      log_(log) {}

std::optional<CalibrationUpdate> CalibrationReloader::poll(const model::Calibration& in_use) {
  const bool first = std::exchange(first_, false);
  if (!watcher_.changed() && !first) return std::nullopt;

  const std::string where = file_.string();
  const auto refuse = [&](std::string why) -> std::optional<CalibrationUpdate> {
    // The loader's messages start with the file's path, which the line names already.
    if (why.rfind(where + ": ", 0) == 0) why.erase(0, where.size() + 2);
    log_ << "ostd: calibration " << where << " refused: " << why << "; keeping the previous one"
         << std::endl;
    refused_last_ = true;
    return std::nullopt;
  };

  calibration::CalibrationRecord record;
  try {
    record = calibration::load_calibration_record(file_);
  } catch (const Error& e) {
    return refuse(e.what());
  }
  if (first && calibration::same_calibration(record.calibration, in_use)) {
    in_use_record_ = record;
    return std::nullopt;
  }
  // Rewritten with the same content (touched, or the same file pushed again): nothing to
  // do. After a refusal it is said, though, so that the log shows the file is good again.
  if (!refused_last_ && in_use_record_ && calibration::same_record(record, *in_use_record_)) {
    return std::nullopt;
  }

  const model::Calibration& c = record.calibration;
  if (c.image_width != in_use.image_width || c.image_height != in_use.image_height) {
    return refuse("image_width × image_height: made at " +
                  size_text(c.image_width, c.image_height) + " but the camera runs at " +
                  size_text(in_use.image_width, in_use.image_height) +
                  " (restart ostd with a camera resolution to match)");
  }
  if (c.display_width != in_use.display_width || c.display_height != in_use.display_height) {
    return refuse("display_width × display_height: made for " +
                  size_text(c.display_width, c.display_height) + " but the display is " +
                  size_text(in_use.display_width, in_use.display_height));
  }

  CalibrationUpdate update;
  if (!same_camera_model(c, in_use)) {
    // MarkerTracker holds the intrinsics it was built with; a new camera model needs a new one.
    try {
      update.tracker = std::make_unique<tracking::MarkerTracker>(
          tracking_, c.camera, c.distortion, tracking::tracker_options(tracking_), layout_);
    } catch (const Error& e) {
      return refuse(e.what());
    }
  }
  update.calibration = c;
  in_use_record_ = record;
  refused_last_ = false;
  log_ << "ostd: calibration reloaded from " << where << " (method " << record.method << ", date "
       << record.date << ")" << std::endl;
  return update;
}

}  // namespace ostd::app
