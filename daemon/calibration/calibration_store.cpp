#include "daemon/calibration/calibration_store.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <system_error>
#include <thread>
#include <utility>

#include "daemon/common/error.hpp"

namespace ostd::calibration {

namespace fs = std::filesystem;

namespace {

// "20260114T093012.123456Z": ISO 8601 basic format, so that names sort by time and hold
// no ':' (which scp and some file systems treat specially). Microseconds, because a
// rollback right after a commit, or a test, writes several entries in one second.
constexpr std::size_t kStampLength = 23;
constexpr std::size_t kMaxMethodInName = 64;

bool is_digit(char c) {
  return c >= '0' && c <= '9';
}

bool is_name_char(char c) {
  return is_digit(c) || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '.' || c == '_' ||
         c == '-';
}

// Whether `name` is `<stamp>-<method><suffix>` (suffix ".yaml" for calibrations) as
// add_to_history writes it.
bool is_history_name(const std::string& name, const std::string& suffix) {
  const std::size_t suffix_length = suffix.size();
  if (name.size() <= kStampLength + 1 + suffix_length) return false;
  for (std::size_t i = 0; i < kStampLength; ++i) {
    const char c = name[i];
    const bool ok = i == 8 ? c == 'T' : i == 15 ? c == '.' : i == 22 ? c == 'Z' : is_digit(c);
    if (!ok) return false;
  }
  if (name[kStampLength] != '-') return false;
  if (name.compare(name.size() - suffix_length, suffix_length, suffix) != 0) return false;
  return std::all_of(name.begin() + kStampLength + 1, name.end() - suffix_length, is_name_char);
}

int64_t stamp_to_us(const std::string& name) {
  std::tm tm{};
  int us = 0;
  std::sscanf(name.c_str(), "%4d%2d%2dT%2d%2d%2d.%6dZ", &tm.tm_year, &tm.tm_mon, &tm.tm_mday,
              &tm.tm_hour, &tm.tm_min, &tm.tm_sec, &us);
  tm.tm_year -= 1900;
  tm.tm_mon -= 1;
  return static_cast<int64_t>(::timegm(&tm)) * 1000000 + us;
}

std::string us_to_stamp(int64_t us) {
  const std::time_t seconds = static_cast<std::time_t>(us / 1000000);
  std::tm tm{};
  gmtime_r(&seconds, &tm);
  char buf[40];
  const std::size_t n = std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%S", &tm);
  std::snprintf(buf + n, sizeof buf - n, ".%06dZ", static_cast<int>(us % 1000000));
  return buf;
}

int64_t utc_now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// The method as it can appear in a file name.
std::string name_part(const std::string& method) {
  std::string out = method.substr(0, kMaxMethodInName);
  for (char& c : out) {
    if (!is_name_char(c)) c = '-';
  }
  return out;
}

std::string id_of(const fs::path& file, const std::string& suffix) {
  const std::string name = file.filename().string();
  return name.substr(0, name.size() - suffix.size());
}

// The well-named history files, oldest first (names sort by time).
std::vector<std::string> history_names(const fs::path& dir, const std::string& suffix) {
  std::vector<std::string> names;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return names;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (is_history_name(name, suffix)) names.push_back(name);
  }
  if (ec) throw Error(dir.string() + ": cannot list the calibration history: " + ec.message());
  std::sort(names.begin(), names.end());
  return names;
}

bool is_leftover_temporary(const std::string& name) {
  // write_file_atomically's ".<name>.tmp-XXXXXX".
  return name.size() > 1 && name[0] == '.' && name.find(".tmp-") != std::string::npos;
}

}  // namespace

// Serialises the writers of one store (a calibration being committed while someone rolls
// back over SSH). Readers need no lock: every file they can see is complete. flock is
// released by the kernel when its holder dies, so a killed writer never blocks the next.
class CalibrationStore::Lock {
 public:
  // Waits up to 10 s for the lock, or with `wait` false takes it only if it is free
  // (held() says whether it was).
  explicit Lock(const fs::path& dir, bool wait = true) {
    const fs::path path = dir / ".lock";
    fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0)
      throw Error(path.string() + ": cannot open the store's lock: " + std::strerror(errno));
    // Bounded, so that a writer stuck on a dead disk gives a message instead of a hang.
    constexpr int kAttempts = 1000;
    for (int attempt = 0;; ++attempt) {
      if (::flock(fd_, LOCK_EX | LOCK_NB) == 0) {
        held_ = true;
        return;
      }
      const int err = errno;
      if (err == EINTR) continue;
      if (!wait && err == EWOULDBLOCK) return;
      if (err != EWOULDBLOCK || attempt >= kAttempts) {
        ::close(fd_);
        throw Error(path.string() + ": cannot lock the calibration store: " +
                    (err == EWOULDBLOCK ? std::string("another ostd has held it for 10 s")
                                        : std::string(std::strerror(err))));
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }
  ~Lock() { ::close(fd_); }
  Lock(const Lock&) = delete;
  Lock& operator=(const Lock&) = delete;

  bool held() const { return held_; }

 private:
  int fd_ = -1;
  bool held_ = false;
};

CalibrationStore::CalibrationStore(fs::path current_file, std::size_t keep, std::string suffix)
    : current_file_(std::move(current_file)),
      keep_(std::max<std::size_t>(keep, 1)),
      suffix_(std::move(suffix)) {}

fs::path CalibrationStore::history_dir() const {
  const fs::path dir = current_file_.parent_path();
  return (dir.empty() ? fs::path(".") : dir) / "history";
}

StoreListing CalibrationStore::list() const {
  StoreListing listing;
  listing.current_file = current_file_;
  try {
    listing.current = load_calibration_record(current_file_);
  } catch (const Error& e) {
    listing.current_problem = e.what();
  }

  const fs::path dir = history_dir();
  std::error_code ec;
  if (fs::is_directory(dir, ec)) {
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
      const fs::path file = it->path();
      const std::string name = file.filename().string();
      // Hidden files are the store's own: its lock and the temporary files of writes.
      if (name.empty() || name[0] == '.') continue;
      if (!is_history_name(name, suffix_)) {
        listing.skipped.push_back(
            {file, file.string() +
                       ": not a history entry (expected a name <UTC timestamp>-<method>.yaml)"});
        continue;
      }
      try {
        StoreEntry entry{id_of(file, suffix_), file, load_calibration_record(file), false};
        entry.current = listing.current && same_record(entry.record, *listing.current);
        listing.history.push_back(std::move(entry));
      } catch (const Error& e) {
        listing.skipped.push_back({file, e.what()});
      }
    }
    if (ec) throw Error(dir.string() + ": cannot list the calibration history: " + ec.message());
  }
  std::sort(listing.history.begin(), listing.history.end(),
            [](const StoreEntry& a, const StoreEntry& b) { return a.id > b.id; });
  std::sort(listing.skipped.begin(), listing.skipped.end(),
            [](const SkippedEntry& a, const SkippedEntry& b) { return a.file > b.file; });
  return listing;
}

StoreEntry CalibrationStore::resolve(const std::string& which, const StoreListing& listing,
                                     bool allow_current) const {
  if (which == "current") {
    if (!allow_current) {
      throw Error(
          "\"current\" is the calibration in use already; name a history entry or "
          "\"previous\"");
    }
    if (!listing.current) throw Error(listing.current_problem);
    StoreEntry entry{"current", current_file_, *listing.current, true};
    for (const StoreEntry& e : listing.history) {
      if (e.current) {
        entry.id = e.id;
        break;
      }
    }
    return entry;
  }
  if (which == "previous") {
    for (const StoreEntry& e : listing.history) {
      if (!e.current) return e;
    }
    throw Error(history_dir().string() +
                ": no previous calibration (the history holds none that differs from the "
                "current one)");
  }
  std::vector<const StoreEntry*> matches;
  for (const StoreEntry& e : listing.history) {
    if (e.id == which) return e;
    if (!which.empty() && e.id.rfind(which, 0) == 0) matches.push_back(&e);
  }
  if (matches.size() == 1) return *matches.front();
  for (const SkippedEntry& s : listing.skipped) {
    if (id_of(s.file, suffix_) == which || s.file.filename() == which) {
      throw Error(s.message + "; it cannot be used");
    }
  }
  if (matches.empty()) {
    throw Error(history_dir().string() + ": no calibration \"" + which +
                "\" (ostd calibration list shows the ids)");
  }
  std::string ids;
  for (const StoreEntry* e : matches) ids += (ids.empty() ? "" : ", ") + e->id;
  throw Error(history_dir().string() + ": \"" + which + "\" is the beginning of " +
              std::to_string(matches.size()) + " ids (" + ids + "); give more of it");
}

std::string CalibrationStore::add_to_history(const std::string& text, const std::string& method) {
  const fs::path dir = history_dir();
  const std::vector<std::string> names = history_names(dir, suffix_);
  // Names must sort in the order of writing, or pruning would delete the newest. A box
  // without a battery-backed clock can boot with a time earlier than its last entry, so
  // the stamp never goes back: it is just after the newest one if the clock is behind it.
  int64_t us = utc_now_us();
  if (!names.empty()) us = std::max(us, stamp_to_us(names.back()) + 1);
  std::string id = us_to_stamp(us) + "-" + name_part(method);
  write_file_atomically(dir / (id + suffix_), text);
  return id;
}

std::vector<fs::path> CalibrationStore::remove_leftover_temporary_files() const {
  std::vector<fs::path> removed;
  const auto remove = [&](const fs::path& file) {
    std::error_code ec;
    if (fs::remove(file, ec)) removed.push_back(file);
  };
  const std::string prefix = "." + current_file_.filename().string() + ".tmp-";
  std::error_code ec;
  const fs::path folder = current_file_.parent_path().empty() ? "." : current_file_.parent_path();
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    if (it->path().filename().string().rfind(prefix, 0) == 0) remove(it->path());
  }
  ec.clear();
  for (fs::directory_iterator it(history_dir(), ec), end; !ec && it != end; it.increment(ec)) {
    if (is_leftover_temporary(it->path().filename().string())) remove(it->path());
  }
  return removed;
}

std::vector<fs::path> CalibrationStore::remove_leftovers() const {
  try {
    std::error_code ec;
    // Writers lock the store in history/; without it, no writer of the store has run.
    if (!fs::is_directory(history_dir(), ec)) return remove_leftover_temporary_files();
    const Lock lock(history_dir(), /*wait=*/false);
    if (!lock.held()) return {};
    return remove_leftover_temporary_files();
  } catch (const Error&) {
    return {};  // a read-only folder, say: nothing can be removed, and nothing is lost
  }
}

void CalibrationStore::prune_history() const {
  // Best effort: by now the new calibration is current, and an old file that cannot be
  // removed only means one entry too many until the next write. Failing here would
  // report a successful commit as a failure.
  const fs::path dir = history_dir();
  std::vector<std::string> names;
  try {
    names = history_names(dir, suffix_);
  } catch (const Error&) {
    return;
  }
  if (names.size() <= keep_) return;
  std::error_code ec;
  for (std::size_t i = 0; i + keep_ < names.size(); ++i) fs::remove(dir / names[i], ec);
}

void CalibrationStore::save_current_if_not_in_history(const StoreListing& listing) {
  const bool in_history = std::any_of(listing.history.begin(), listing.history.end(),
                                      [](const StoreEntry& e) { return e.current; });
  if (!listing.current || in_history) return;
  // The bytes as they are, comments included; checked again in case they changed since
  // the listing read them.
  const std::string text = read_calibration_text(current_file_);
  add_to_history(text, parse_calibration_record(current_file_.string(), text).method);
}

StoreEntry CalibrationStore::commit(const CalibrationRecord& record) {
  CalibrationRecord r = record;
  if (r.date.empty()) r.date = utc_now_iso();
  const std::string where = current_file_.string();
  // Formatting checks every rule: a refused calibration is thrown here, before any write.
  const std::string text = format_calibration_record(where, r);

  const std::string id =
      write_checked(text, r.method, [this] { save_current_if_not_in_history(list()); });
  return {id, history_dir() / (id + suffix_), parse_calibration_record(where, text), true};
}

std::string CalibrationStore::write_checked(const std::string& text, const std::string& method,
                                            const std::function<void()>& save_current) {
  const std::string where = current_file_.string();
  const fs::path folder = current_file_.parent_path().empty() ? "." : current_file_.parent_path();
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) {
    throw Error(where + ": cannot store a calibration: the folder " + folder.string() +
                " does not exist");
  }
  fs::create_directory(history_dir(), ec);
  if (ec)
    throw Error(history_dir().string() + ": cannot create the history folder: " + ec.message());

  const Lock lock(history_dir());
  remove_leftover_temporary_files();
  save_current();
  std::string id = add_to_history(text, method);
  write_file_atomically(current_file_, text);
  prune_history();
  return id;
}

fs::path CalibrationStore::commit_text(
    const std::string& text, const std::string& method,
    const std::function<std::string(const std::string&)>& method_of) {
  const std::string id = write_checked(text, method, [&] {
    // The current file's bytes, when it is readable and of this kind and no history entry
    // holds them, go to history first: they may be rolled back to by hand.
    std::string current;
    try {
      current = read_calibration_text(current_file_);
    } catch (const Error&) {
      return;  // none yet, or unreadable: nothing to keep
    }
    std::string current_method;
    try {
      current_method = method_of(current);
    } catch (const Error&) {
      return;  // not a file of this kind
    }
    for (const std::string& name : history_names(history_dir(), suffix_)) {
      try {
        if (read_calibration_text(history_dir() / name) == current) return;
      } catch (const Error&) {
      }
    }
    add_to_history(current, current_method);
  });
  return history_dir() / (id + suffix_);
}

std::vector<fs::path> CalibrationStore::history_files() const {
  std::vector<fs::path> files;
  for (const std::string& name : history_names(history_dir(), suffix_))
    files.push_back(history_dir() / name);
  std::reverse(files.begin(), files.end());
  return files;
}

ShownCalibration CalibrationStore::show(const std::string& which) const {
  const StoreListing listing = list();
  ShownCalibration shown{resolve(which, listing, /*allow_current=*/true), ""};
  // The record is parsed again from exactly the bytes returned, so the two agree even if
  // the file was replaced since list() read it.
  shown.text = read_calibration_text(shown.entry.file);
  shown.entry.record = parse_calibration_record(shown.entry.file.string(), shown.text);
  shown.entry.current = listing.current && same_record(shown.entry.record, *listing.current);
  return shown;
}

RollbackResult CalibrationStore::rollback(const std::string& which) {
  std::error_code ec;
  if (!fs::is_directory(history_dir(), ec)) {
    throw Error(history_dir().string() + ": no calibration history, so nothing to roll back to");
  }
  const Lock lock(history_dir());
  const StoreListing listing = list();
  const StoreEntry target = resolve(which, listing, /*allow_current=*/false);
  const std::string text = read_calibration_text(target.file);
  CalibrationRecord record;
  try {
    record = parse_calibration_record(target.file.string(), text);
  } catch (const Error& e) {
    throw Error(std::string(e.what()) + "; the current calibration is unchanged");
  }

  remove_leftover_temporary_files();
  save_current_if_not_in_history(listing);
  const std::string id = add_to_history(text, record.method);
  write_file_atomically(current_file_, text);
  prune_history();
  return {target.id, {id, history_dir() / (id + suffix_), record, true}};
}

StoreEntry commit_calibration(const std::filesystem::path& file,
                              const model::Calibration& calibration, const std::string& method,
                              std::optional<double> rms_px) {
  CalibrationRecord record;
  record.calibration = calibration;
  record.method = method;
  record.rms_px = rms_px;
  return CalibrationStore(file).commit(record);
}

}  // namespace ostd::calibration
