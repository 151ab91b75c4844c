#pragma once
// The daemon's side of a training session: where its file goes, what old sessions make
// room for it, and the frame loop's frames, pictures and events handed to the session
// file's writer (daemon/sessions/session_file.hpp). Nothing here may stop the overlay:
// a session that cannot be started or stops recording is logged once, and the loop goes on.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <ostream>
#include <string>

#include <opencv2/core/mat.hpp>

#include "daemon/config/config.hpp"
#include "daemon/sessions/session_file.hpp"

namespace ostd::runtime {

// session.dir, or $STATE_DIRECTORY/sessions when that is set; empty: no recording.
std::filesystem::path sessions_dir(const config::SessionConfig& session);

// `<UTC time>-<trainee>.sqlite`, the trainee's name reduced to letters, digits, '-' and '_'.
std::string session_file_name(const std::string& utc_compact, const std::string& trainee);

// Removes the oldest session files of `dir` until the others and `room_bytes` fit in
// `keep_bytes`; returns the files removed. Files that are not sessions are left alone.
std::vector<std::filesystem::path> prune_sessions(const std::filesystem::path& dir,
                                                  uint64_t keep_bytes, uint64_t room_bytes);

class SessionRecording {
 public:
  // A session file in sessions_dir(config) with `info`, or nullptr (and a line on `log`
  // saying why) when recording is off or the file cannot be made.
  static std::unique_ptr<SessionRecording> start(const config::SessionConfig& config,
                                                 sessions::SessionInfo info, std::ostream& log);

  // Records a frame, numbered by the recording (sample.frame is not used), and the
  // camera's picture of it every picture_every frames.
  void frame(const sessions::FrameSample& sample, const cv::Mat& gray);
  // Records an event at the frame about to be recorded (events come before their
  // frame's picture is drawn: a press, the alarm of the figures being drawn).
  void event(int64_t t_us, std::string kind, std::string detail);
  uint64_t frames_recorded() const { return next_frame_; }
  const std::filesystem::path& file() const { return writer_->file(); }
  // Empty while recording, else why it stopped (logged once, at the first frame after).
  std::string problem() const { return writer_->problem(); }

 private:
  SessionRecording(std::unique_ptr<sessions::SessionWriter> writer, int picture_every,
                   std::ostream& log)
      : writer_(std::move(writer)), picture_every_(picture_every), log_(log) {}
  void check();

  std::unique_ptr<sessions::SessionWriter> writer_;
  int picture_every_ = 0;
  std::ostream& log_;
  bool stopped_logged_ = false;
  uint64_t next_frame_ = 0;
};

}  // namespace ostd::runtime
