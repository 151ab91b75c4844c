#pragma once
// The session file: an SQLite 3 database, so that any tool reads it (Python's sqlite3,
// R, a spreadsheet's ODBC, the sqlite3 shell) and a power cut loses at most the last
// fraction of a second, never the file. The README's "Session files" documents the
// tables for people; this header is the contract for the code.
//
//   info(key TEXT PRIMARY KEY, value TEXT)       the session's facts (kInfo* keys below)
//   frames(frame INTEGER PRIMARY KEY, t_capture_us, t_present_us,
//          jaw_state, jaw_{x,y,z,qw,qx,qy,qz}, drawn_{x,…,qz}, tool_state, tool_{x,…,qz},
//          tip_{x,y,z}, axis_{x,y,z}, entry_offset_mm, angle_deg, depth_remaining_mm,
//          nerve_mm, alarm, brightness)
//   events(t_us, frame, kind, detail)
//   pictures(frame INTEGER PRIMARY KEY, jpeg BLOB)  the camera's picture now and then
//
// A pose is its translation (mm) and its rotation as a unit quaternion (w, x, y, z) of
// body → camera; NULL when the body was not drawn. States are the words of to_string().
// The database's application_id is kApplicationId and its user_version kFormatVersion.
//
// The writer never makes the frame loop wait for the disk: add() queues, a thread of
// its own writes a transaction about every flush interval. When the disk refuses (full,
// an I/O error, the file's size cap) or the queue overflows, the recording stops, what
// was committed stays readable, and problem() says why; the frame loop goes on.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "daemon/sessions/session_record.hpp"

namespace ostd::sessions {

inline constexpr int32_t kApplicationId = 0x6f737464;  // "ostd"
inline constexpr int kFormatVersion = 1;

// The info keys ostd writes (others may be added by later versions and are kept).
inline constexpr std::string_view kInfoOstdVersion = "ostd_version";
inline constexpr std::string_view kInfoStartedUtc = "started_utc";
inline constexpr std::string_view kInfoEndedUtc = "ended_utc";
inline constexpr std::string_view kInfoTrainee = "trainee";
inline constexpr std::string_view kInfoConfigFile = "config_file";
inline constexpr std::string_view kInfoConfigVersion = "config_version";
inline constexpr std::string_view kInfoCaseFile = "case_file";
inline constexpr std::string_view kInfoCaseName = "case_name";
inline constexpr std::string_view kInfoCaseVersion = "case_version";
inline constexpr std::string_view kInfoCalibrationFile = "calibration_file";
inline constexpr std::string_view kInfoCalibrationId = "calibration_id";
inline constexpr std::string_view kInfoToolFile = "tool_file";
inline constexpr std::string_view kInfoToolCalibrationId = "tool_calibration_id";
inline constexpr std::string_view kInfoDisplaySize = "display_size";   // "430x240"
inline constexpr std::string_view kInfoStopped = "recording_stopped";  // why, if it did

struct WriterOptions {
  // How often the writer thread commits what was queued.
  std::chrono::milliseconds flush_interval{250};
  // Queued but not yet written; beyond it the disk is too slow and the recording stops
  // (at 60 fps, 50 s of frames).
  std::size_t max_queued = 3000;
  // A cap on the file's size (0: none but the disk's own).
  uint64_t max_bytes = 0;
};

class SessionWriter {
 public:
  // Creates `file` (which must not exist yet; its folder must) with the tables and
  // `info`. Throws ostd::Error naming the file and SQLite's reason.
  SessionWriter(const std::filesystem::path& file, const SessionInfo& info,
                const WriterOptions& options = {});
  // Writes what is still queued and the end time, then closes the file.
  ~SessionWriter();
  SessionWriter(const SessionWriter&) = delete;
  SessionWriter& operator=(const SessionWriter&) = delete;

  // Queue for the writer thread; false (and nothing queued) once the recording stopped.
  bool add(const FrameSample& frame);
  bool add(const SessionEvent& event);
  bool add_picture(uint64_t frame, std::vector<unsigned char> jpeg);
  // The picture is made by `encode` on the writer's thread (a JPEG encoder takes a few
  // ms, which the frame loop must not wait for); an empty result writes no picture.
  bool add_picture(uint64_t frame, std::function<std::vector<unsigned char>()> encode);
  bool set_info(std::string_view key, std::string value);

  // Waits until everything queued so far is written (or the recording stopped).
  void flush();

  // Empty while recording; once it stopped, why (names the file).
  std::string problem() const;
  const std::filesystem::path& file() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct RecordedSession {
  std::filesystem::path file;
  SessionInfo info;
  std::vector<FrameSample> frames;       // in frame order
  std::vector<SessionEvent> events;      // in time order
  std::vector<uint64_t> picture_frames;  // frames that have a camera picture, ascending

  // The info value of `key`, or nullopt.
  std::optional<std::string> info_value(std::string_view key) const;
};

// The median interval between the recorded captures, µs (0 with fewer than two frames):
// the session's frame period for a video's rate and for the last frame's duration.
int64_t median_frame_interval_us(const RecordedSession& session);

// Reads a whole session file. Throws ostd::Error naming the file and what is wrong: not
// an SQLite file, not a session (application_id), a newer format, a table or column
// missing, a value out of range (naming the frame and column).
RecordedSession read_session(const std::filesystem::path& file);

// The JPEG of the camera picture recorded at `frame`; empty when there is none.
std::vector<unsigned char> read_picture(const std::filesystem::path& file, uint64_t frame);

}  // namespace ostd::sessions
