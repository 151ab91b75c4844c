#pragma once
// A calibration on disk ↔ model::Calibration. The file is YAML as cv::FileStorage reads
// and writes it (`%YAML:1.0`), so OpenCV's own tools and scripts can produce it; its keys
// are documented in config/calibration/README.md.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "daemon/model/calibration.hpp"

namespace ostd::calibration {

// The schema_version this code reads and writes. The keys added after the first release
// (display_projection, camera_id, display_id, residuals) are all optional with a default
// that means what a file without them always meant, so every version 1 file keeps its
// meaning and the version stays 1.
inline constexpr int kSchemaVersion = 1;

// A calibration is a few KiB (with a solver's residuals); anything larger is the wrong
// file, and is refused before it is read (so is anything that is not a regular file).
inline constexpr std::uintmax_t kMaxCalibrationBytes = 256 * 1024;
// The largest display side a calibration may name, in pixels: what every GL ES 3 device
// ostd runs on is expected to draw (4K microdisplays are 3840 wide). The device's own
// limit, GL_MAX_RENDERBUFFER_SIZE, is checked when the display opens.
inline constexpr int kMaxDisplaySide = 4096;

// What the file says about a calibration besides the model: where it came from and what
// it was made for. Kept out of model::Calibration, which is the maths and nothing else.
struct CalibrationRecord {
  model::Calibration calibration;
  std::string method;  // how it was obtained, e.g. "paper-table-1", "spaam"; never empty
  // When it was made. Files written by ostd hold UTC ISO 8601; saving a record whose date
  // is empty writes the current UTC time.
  std::string date;
  // The tracking camera and the microdisplay it was made for, e.g.
  // "v4l2:usb-046d_0825-video-index0" and "kopin-lcos-430x240"; "unknown" when not said.
  std::string camera_id = "unknown";
  std::string display_id = "unknown";
  // residuals.rms_px: the solver's RMS residual in pixels; empty when not measured (the
  // paper's Table 1, for one, gives none).
  std::optional<double> rms_px;
};

// Every value equal, exactly: the numbers bit for bit, the strings byte for byte.
bool same_calibration(const model::Calibration& a, const model::Calibration& b);
bool same_record(const CalibrationRecord& a, const CalibrationRecord& b);

// Reads and checks a calibration file. Every failure is an ostd::Error whose message
// starts with the path and names the key and what was expected, e.g.
// "config/calibration/paper-device.yaml: scale_factor: expected a number > 0, got -1".
// A file that cannot be opened or parsed (truncated, corrupt, not YAML) is such an error
// too, never a crash: only a regular file of at most kMaxCalibrationBytes is read, and its
// text must keep the limits of yaml_limits.hpp (nesting, duplicate keys, integers) before
// OpenCV parses it.
model::Calibration load_calibration(const std::filesystem::path& path);
CalibrationRecord load_calibration_record(const std::filesystem::path& path);

// Checks `calibration` with the same rules as load_calibration, then replaces `path`
// atomically: the YAML goes to a temporary file in the same folder, is fsync'ed, renamed
// over `path`, and the folder is fsync'ed. A crash or power cut at any point leaves either
// the old file or the new one, never half of one. An invalid calibration throws
// ostd::Error before anything is written. `method` says how it was obtained (e.g.
// "paper-table-1", "spaam"); the date written is the current UTC time.
void save_calibration(const std::filesystem::path& path, const model::Calibration& calibration,
                      const std::string& method);
// The same for a whole record: method, date (empty: now), ids and residuals as given.
void save_calibration_record(const std::filesystem::path& path, const CalibrationRecord& record);

// The pieces the calibration store builds on, so that it checks and writes exactly what
// the functions above do. `where` starts every message (a path, normally).
//
// Parses and checks a calibration held in memory.
CalibrationRecord parse_calibration_record(const std::string& where, const std::string& text);
// The file text of a record, after checking it with the rules of load (date empty: now).
std::string format_calibration_record(const std::string& where, const CalibrationRecord& record);
// The bytes of a file that is small enough to be a calibration; ostd::Error otherwise.
std::string read_calibration_text(const std::filesystem::path& path);
// Replaces `path` with `bytes` as save_calibration does: temporary file in the same
// folder, fsync, rename, fsync of the folder. The temporary file is named
// ".<name>.tmp-XXXXXX"; one left by a writer that was killed is never read as a
// calibration, and the store removes it on its next write.
void write_file_atomically(const std::filesystem::path& path, const std::string& bytes);

// Now in UTC as ISO 8601 ("2026-12-14T06:58:00Z"), the form of CalibrationRecord::date.
std::string utc_now_iso();

}  // namespace ostd::calibration
