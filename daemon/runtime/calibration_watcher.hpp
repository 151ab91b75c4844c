#pragma once
// The running daemon picks up a new calibration without a restart: the store, a
// calibration command or a file pushed over SSH replaces the calibration file, and the
// frame loop takes the new one between two frames, or keeps drawing with the one it has
// when the new file is refused.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <ostream>
#include <vector>

#include "daemon/calibration/calibration_file.hpp"
#include "daemon/config/case.hpp"
#include "daemon/config/config.hpp"
#include "daemon/model/calibration.hpp"
#include "daemon/tracking/marker_tracker.hpp"

namespace ostd::runtime {

// Tells whether a file has been written or replaced. inotify on the file's folder, for
// IN_CLOSE_WRITE (written in place and closed) and IN_MOVED_TO (renamed into place, as
// every atomic writer does) of that name: a watch on the file itself would follow the old
// inode away on the first rename. The folder itself can go too (renamed away and made
// again, replaced by another one renamed over it, removed): a watch on its parent sees its
// name come and go, and the folder's path is checked twice a second besides, so the watch
// always follows the configured path, never an inode that used to be there. Without
// inotify (the per-user limit of instances is used up, say) it compares the file's inode,
// size and mtime every 0.5 s instead.
class CalibrationWatcher {
 public:
  explicit CalibrationWatcher(std::filesystem::path file);
  ~CalibrationWatcher();
  CalibrationWatcher(const CalibrationWatcher&) = delete;
  CalibrationWatcher& operator=(const CalibrationWatcher&) = delete;

  // Never blocks: one read(2) that returns at once, and a stat(2) twice a second. True
  // once for any number of changes since the previous call.
  bool changed();

 private:
  struct Identity {
    bool exists = false;
    uint64_t device = 0, inode = 0;
    int64_t size = 0, mtime_ns = 0;
    bool operator==(const Identity&) const = default;
    bool same_object(const Identity& o) const {
      return exists == o.exists && device == o.device && inode == o.inode;
    }
  };
  static Identity identity(const std::filesystem::path& path);
  // Watches the folder now at the configured path (and its parent); true when a
  // folder is there and holds the file, i.e. when what the path names may be new.
  bool arm();
  void fall_back_to_polling();

  std::filesystem::path file_;
  std::filesystem::path dir_;  // absolute
  std::string name_;           // the file name inotify reports
  std::string dir_name_;       // the folder's name as its parent's watch reports it
  int inotify_fd_ = -1;
  int dir_watch_ = -1, parent_watch_ = -1;
  Identity watched_dir_;  // the folder dir_watch_ is on (exists false: none)
  Identity last_;         // polling: the file as last seen
  int64_t next_poll_us_ = 0;
};

struct CalibrationUpdate {
  model::Calibration calibration;
  // A tracker built for the new intrinsics and distortion; null when they did not change
  // and the running tracker stays.
  std::unique_ptr<tracking::MarkerTracker> tracker;
  std::string description;  // "calibration reloaded from FILE (method M, date D)"
};

// Loads and checks the calibration file when the watcher says it changed, and logs one
// line either way:
//   ostd: calibration reloaded from FILE (method M, date D)
//   ostd: calibration FILE refused: <why>; keeping the previous one
// A new calibration must fit what is running: the camera resolution it was made at and
// the display size are those of the camera and display already open (changing them
// needs a restart), so a calibration that differs in them is refused too.
class CalibrationReloader {
 public:
  // `tracking`, `layout` and `tool` (the tool's markers, when there is a tool) build the
  // tracker a new camera model needs (as the daemon's own tracker was built).
  CalibrationReloader(std::filesystem::path file, config::TrackingConfig tracking,
                      std::ostream& log, std::vector<config::LayoutMarker> layout = {},
                      std::vector<config::LayoutMarker> tool = {});

  // Once per frame, with the calibration in use. The first call also checks the file
  // once, so that a change made between the daemon's start-up load and the watch being
  // set up is not missed; it logs nothing when the file still holds `in_use`.
  std::optional<CalibrationUpdate> poll(const model::Calibration& in_use);
  // The next poll checks the file against its `in_use` as the first one does: for a
  // loop started again with the session's calibration (a new generation of the service)
  // while the file holds a newer one, taken by the loop before.
  void recheck() { first_ = true; }

 private:
  std::filesystem::path file_;
  CalibrationWatcher watcher_;
  config::TrackingConfig tracking_;
  std::vector<config::LayoutMarker> layout_;
  std::vector<config::LayoutMarker> tool_;
  std::ostream& log_;
  bool first_ = true;
  bool refused_last_ = false;
  // What the file held when last taken, to skip a rewrite with the same content.
  std::optional<calibration::CalibrationRecord> in_use_record_;
};

}  // namespace ostd::runtime
