#pragma once
// A calibration on disk ↔ model::Calibration. The file is YAML as cv::FileStorage reads
// and writes it (`%YAML:1.0`), so OpenCV's own tools and scripts can produce it; its keys
// are documented in config/calibration/README.md.
#include <filesystem>
#include <string>

#include "daemon/model/calibration.hpp"

namespace ostd::calibration {

// The schema_version this code reads and writes.
inline constexpr int kSchemaVersion = 1;

// Reads and checks a calibration file. Every failure is an ostd::Error whose message
// starts with the path and names the key and what was expected, e.g.
// "config/calibration/paper-device.yaml: scale_factor: expected a number > 0, got -1".
// A file that cannot be opened or parsed (truncated, corrupt, not YAML) is such an error
// too, never a crash.
model::Calibration load_calibration(const std::filesystem::path& path);

// Checks `calibration` with the same rules as load_calibration, then replaces `path`
// atomically: the YAML goes to a temporary file in the same folder, is fsync'ed, renamed
// over `path`, and the folder is fsync'ed. A crash or power cut at any point leaves either
// the old file or the new one, never half of one. An invalid calibration throws
// ostd::Error before anything is written. `method` says how it was obtained (e.g.
// "paper-table-1", "spaam"); the date written is the current UTC time.
void save_calibration(const std::filesystem::path& path, const model::Calibration& calibration,
                      const std::string& method);

}  // namespace ostd::calibration
