#pragma once
// The calibration store: the calibration the daemon uses now and the last N it used, so
// that a new calibration can be tried and taken back without ever losing a good one.
//
// The store is the folder of the configured calibration file. That file is the current
// calibration (what the daemon reads); `<folder>/history/` holds one file per calibration
// that has been made current, named `<UTC timestamp>-<method>.yaml`, e.g.
// `20260114T093012.123456Z-spaam.yaml`; the name without `.yaml` is its id. Every file
// is written whole or not at all (write_file_atomically), history before current, so a
// writer killed at any point leaves the current file either as it was or as the new one.
#include <cstddef>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "daemon/calibration/calibration_file.hpp"

namespace ostd::calibration {

struct StoreEntry {
  std::string id;  // the file name without .yaml; "current" for a current file not in history
  std::filesystem::path file;
  CalibrationRecord record;
  bool current = false;  // its content is the current file's (values and metadata, exactly)
};

// A history file that could not be read, and why (the message names the file).
struct SkippedEntry {
  std::filesystem::path file;
  std::string message;
};

struct StoreListing {
  std::filesystem::path current_file;
  // The current calibration; empty when the file is missing or refused, and then
  // current_problem says why.
  std::optional<CalibrationRecord> current;
  std::string current_problem;
  std::vector<StoreEntry> history;    // newest first
  std::vector<SkippedEntry> skipped;  // unreadable history files, left out of `history`
};

// What a rollback did: the history entry it restored, and the new entry that records it.
struct RollbackResult {
  std::string restored_id;
  StoreEntry recorded;
};

// One calibration with the exact bytes of its file.
struct ShownCalibration {
  StoreEntry entry;
  std::string text;
};

class CalibrationStore {
 public:
  static constexpr std::size_t kDefaultKeep = 10;

  // `current_file` is the configured calibration file; its folder must exist. `keep`
  // (at least 1) is how many history files commit and rollback leave. `suffix` ends the
  // history files' names: ".yaml" for device calibrations; another kind of file kept
  // this way (the tool's pivot calibration, ".toml") uses commit_text and history_files.
  explicit CalibrationStore(std::filesystem::path current_file, std::size_t keep = kDefaultKeep,
                            std::string suffix = ".yaml");

  const std::filesystem::path& current_file() const { return current_file_; }
  std::filesystem::path history_dir() const;

  // Checks `record` with the rules of load_calibration and refuses it (ostd::Error,
  // nothing written) if it breaks one; otherwise writes it to history, then makes it the
  // current file, then drops the oldest history files beyond `keep`. A date left empty
  // is the current UTC time. A readable current file that is not in history yet (the
  // shipped one, or one pushed by hand) is first saved to history, so that commit never
  // throws away a calibration that was in use. Returns the new history entry.
  StoreEntry commit(const CalibrationRecord& record);

  // The store's writing for a file of another kind than a device calibration: `text`,
  // already checked by the caller, becomes a history entry named after `method` and then
  // the current file, exactly as commit() writes (lock, write-then-rename, pruning). A
  // current file not in history yet is saved there first when `method_of` reads it (it
  // returns its method, or throws ostd::Error for a file that is not of this kind).
  // Returns the new history file.
  std::filesystem::path commit_text(
      const std::string& text, const std::string& method,
      const std::function<std::string(const std::string&)>& method_of);
  // The history files, newest first (of any kind: by name only).
  std::vector<std::filesystem::path> history_files() const;

  // Everything in the store; unreadable history files are reported in `skipped`, never
  // thrown. Throws ostd::Error only when the history folder exists but cannot be listed.
  StoreListing list() const;

  // "current", "previous", an id or an unambiguous beginning of one (see resolve).
  // Throws ostd::Error when there is no such entry or its file is refused.
  ShownCalibration show(const std::string& which) const;

  // Makes history entry `which` (an id, a beginning of one, or "previous") the current
  // calibration: the entry is read and checked first, and a refused one leaves the
  // current file untouched. The rollback is itself recorded, as a new history entry with
  // the same content, so that "previous" afterwards undoes it.
  RollbackResult rollback(const std::string& which);

  // What writers killed mid-write leave behind: their temporary files, in the folder and
  // in history/. The daemon calls this when it starts, so that they do not pile up; a
  // commit or rollback removes them too. Done only while no writer holds the store (one
  // that does is using its temporary file), and never throws: it returns the files it
  // removed, none when the store is busy or there is nothing to remove.
  std::vector<std::filesystem::path> remove_leftovers() const;

 private:
  class Lock;

  // "previous" is the newest history entry whose content differs from the current file
  // (the newest readable one when the current file is refused); otherwise an exact id or
  // the one id beginning with `which`. "current" is allowed only when `allow_current`.
  StoreEntry resolve(const std::string& which, const StoreListing& listing,
                     bool allow_current) const;
  // Under the lock: leftovers removed, save_current(), `text` into history and made the
  // current file, history pruned. Returns the new entry's id.
  std::string write_checked(const std::string& text, const std::string& method,
                            const std::function<void()>& save_current);
  // Writes `text` as a new history entry named after `method`; returns its id.
  std::string add_to_history(const std::string& text, const std::string& method);
  // A readable current file that matches no history entry is copied into history before
  // it is replaced, so that it can be rolled back to.
  void save_current_if_not_in_history(const StoreListing& listing);
  std::vector<std::filesystem::path> remove_leftover_temporary_files() const;
  void prune_history() const;

  std::filesystem::path current_file_;
  std::size_t keep_;
  std::string suffix_;
};

// How a calibration command saves its result: through the store of `file`'s folder, so
// the calibration it replaces stays in history and can be rolled back to. Returns the
// new history entry.
StoreEntry commit_calibration(const std::filesystem::path& file,
                              const model::Calibration& calibration, const std::string& method,
                              std::optional<double> rms_px = std::nullopt);

}  // namespace ostd::calibration
