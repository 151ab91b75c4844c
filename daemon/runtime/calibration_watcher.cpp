#include "daemon/runtime/calibration_watcher.hpp"

#include <sys/inotify.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>
#include <utility>

#include "daemon/calibration/calibration_store.hpp"
#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"

namespace ostd::runtime {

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
  std::error_code ec;
  const std::filesystem::path dir = file_.parent_path().empty() ? "." : file_.parent_path();
  dir_ = std::filesystem::absolute(dir, ec).lexically_normal();
  if (ec) dir_ = dir;
  if (dir_.filename().empty()) dir_ = dir_.parent_path();  // "/etc/ostd/" → "/etc/ostd"
  dir_name_ = dir_.filename().string();
  inotify_fd_ = ::inotify_init1(IN_NONBLOCK | IN_CLOEXEC);
  if (inotify_fd_ < 0) {
    fall_back_to_polling();
    return;
  }
  arm();
  next_poll_us_ = monotonic_us() + kPollPeriodUs;
}

CalibrationWatcher::~CalibrationWatcher() {
  if (inotify_fd_ >= 0) ::close(inotify_fd_);
}

CalibrationWatcher::Identity CalibrationWatcher::identity(const std::filesystem::path& path) {
  struct stat st {};
  Identity id;
  if (::stat(path.c_str(), &st) != 0) return id;
  id.exists = true;
  id.device = st.st_dev;
  id.inode = st.st_ino;
  id.size = st.st_size;
  id.mtime_ns = static_cast<int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
  return id;
}

bool CalibrationWatcher::arm() {
  // Old watches go first; their IN_IGNORED events carry the old descriptors, which no
  // longer match and so are not taken for a loss of the new ones.
  if (dir_watch_ >= 0) ::inotify_rm_watch(inotify_fd_, dir_watch_);
  if (parent_watch_ >= 0) ::inotify_rm_watch(inotify_fd_, parent_watch_);
  dir_watch_ = parent_watch_ = -1;
  const std::filesystem::path parent = dir_.parent_path();
  if (!parent.empty() && parent != dir_) {
    parent_watch_ = ::inotify_add_watch(inotify_fd_, parent.c_str(),
                                        IN_CREATE | IN_MOVED_TO | IN_MOVED_FROM | IN_DELETE |
                                            IN_MOVE_SELF | IN_DELETE_SELF | IN_ONLYDIR);
  }
  // The identity is taken before the watch is added: if the folder is replaced in
  // between, the next check sees a folder other than the recorded one and arms again.
  watched_dir_ = identity(dir_);
  if (!watched_dir_.exists) return false;
  dir_watch_ = ::inotify_add_watch(
      inotify_fd_, dir_.c_str(),
      IN_CLOSE_WRITE | IN_MOVED_TO | IN_MOVE_SELF | IN_DELETE_SELF | IN_ONLYDIR);
  if (dir_watch_ < 0) {
    if (errno == ENOENT || errno == ENOTDIR) {
      watched_dir_ = Identity{};  // gone again: the parent's watch or the check sees it return
      return false;
    }
    fall_back_to_polling();  // no watches left (ENOSPC) or not allowed: stat instead
    return false;
  }
  return identity(file_).exists;
}

void CalibrationWatcher::fall_back_to_polling() {
  if (inotify_fd_ >= 0) ::close(inotify_fd_);
  inotify_fd_ = -1;
  dir_watch_ = parent_watch_ = -1;
  last_ = identity(file_);
  next_poll_us_ = monotonic_us() + kPollPeriodUs;
}

bool CalibrationWatcher::changed() {
  if (inotify_fd_ < 0) {
    const int64_t now = monotonic_us();
    if (now < next_poll_us_) return false;
    next_poll_us_ = now + kPollPeriodUs;
    const Identity id = identity(file_);
    // A file that is missing for a moment is not a change to act on; its return is.
    if (id == last_ || !id.exists) {
      last_ = id;
      return false;
    }
    last_ = id;
    return true;
  }
  bool hit = false;
  bool rearm = false;  // the folder at the path may not be the one watched any more
  alignas(struct inotify_event) char buf[4096];
  for (;;) {
    const ssize_t n = ::read(inotify_fd_, buf, sizeof buf);
    if (n <= 0) break;  // EAGAIN: nothing more queued
    for (ssize_t at = 0; at < n;) {
      const auto* event = reinterpret_cast<const struct inotify_event*>(buf + at);
      at += static_cast<ssize_t>(sizeof(struct inotify_event) + event->len);
      if ((event->mask & IN_Q_OVERFLOW) != 0) {  // events were lost: look at everything
        hit = true;
        rearm = true;
        continue;
      }
      const bool lost = (event->mask & (IN_IGNORED | IN_MOVE_SELF | IN_DELETE_SELF)) != 0;
      if (event->wd == dir_watch_) {
        if (lost) rearm = true;
        if (event->len > 0 && name_ == event->name) hit = true;
      } else if (event->wd == parent_watch_) {
        if (lost || (event->len > 0 && dir_name_ == event->name)) rearm = true;
      }
    }
  }
  const int64_t now = monotonic_us();
  if (!rearm && now >= next_poll_us_) {
    // What no event tells: a folder higher up renamed, a file system mounted over it.
    next_poll_us_ = now + kPollPeriodUs;
    rearm = !identity(dir_).same_object(watched_dir_);
  }
  if (rearm && arm()) hit = true;
  return hit;
}

CalibrationReloader::CalibrationReloader(std::filesystem::path file,
                                         config::TrackingConfig tracking, std::ostream& log,
                                         std::vector<config::LayoutMarker> layout,
                                         std::vector<config::LayoutMarker> tool)
    : file_(std::move(file)),
      watcher_(file_),
      tracking_(std::move(tracking)),
      layout_(std::move(layout)),
      tool_(std::move(tool)),
      log_(log) {
  // The daemon starting is when the store's leftovers are cleaned: temporary files of
  // writers killed mid-write, which would otherwise pile up for ever.
  for (const std::filesystem::path& removed :
       calibration::CalibrationStore(file_).remove_leftovers())
    log_ << "ostd: removed " << removed.string()
         << ", left by a calibration writer that was stopped" << std::endl;
}

std::optional<CalibrationUpdate> CalibrationReloader::poll(const model::Calibration& in_use) {
  const bool first = std::exchange(first_, false);
  if (!watcher_.changed() && !first) return std::nullopt;

  const std::string where = file_.string();
  const auto refuse = [&](std::string why) -> std::optional<CalibrationUpdate> {
    // The loader's messages start with the file's path, which the line names already;
    // "FILE:LINE: why" keeps its line.
    if (why.rfind(where + ": ", 0) == 0) {
      why.erase(0, where.size() + 2);
    } else if (why.rfind(where + ":", 0) == 0) {
      why = "line " + why.substr(where.size() + 1);
    }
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
  if (!first && !refused_last_ && in_use_record_ &&
      calibration::same_record(record, *in_use_record_)) {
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
          tracking_, c.camera, c.distortion, tracking::tracker_options(tracking_), layout_, tool_);
    } catch (const Error& e) {
      return refuse(e.what());
    }
  }
  update.calibration = c;
  in_use_record_ = record;
  refused_last_ = false;
  update.description = "calibration reloaded from " + where + " (method " + record.method +
                       ", date " + record.date + ")";
  log_ << "ostd: " << update.description << std::endl;
  return update;
}

}  // namespace ostd::runtime
