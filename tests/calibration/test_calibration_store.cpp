// The calibration store: commit, list, show and rollback; the history keeps the last N;
// a bad file is refused and never replaces the current one; and a writer killed at any
// moment never leaves a current calibration that cannot be read.
#include <fcntl.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "daemon/calibration/calibration_store.hpp"
#include "daemon/common/error.hpp"
#include "tests/calibration/file_helpers.hpp"

namespace ostd::calibration {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::MatchesRegex;
using ::testing::Not;
using ::testing::StartsWith;

using test::kPaperDevice;

using test::read;
using test::write;

std::vector<std::string> names_in(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

std::vector<std::string> ids(const std::vector<StoreEntry>& entries) {
  std::vector<std::string> out;
  out.reserve(entries.size());
  for (const StoreEntry& e : entries) out.push_back(e.id);
  return out;
}

// A valid record that differs from the others made here in `n` (the scale factor and the
// method), with a fixed date so that records compare equal after a round trip.
CalibrationRecord record(int n, const std::string& method = "eye") {
  CalibrationRecord r;
  r.calibration.camera = {520.7812, 520.6107, 330.9274, 237.5057, -0.1944};
  r.calibration.T_eye_cam(0, 3) = -121.241;
  r.calibration.scale_factor = 1.0 + n / 8.0;
  r.method = method;
  r.date = "2026-01-" + std::to_string(10 + n % 20) + "T09:30:12Z";
  r.camera_id = "v4l2:usb-046d_0825-video-index0";
  r.display_id = "kopin-lcos-430x240";
  r.rms_px = 0.25 * n;
  return r;
}

class Store : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = (fs::temp_directory_path() / "ostd-store-test-XXXXXX").string();
    ASSERT_NE(mkdtemp(tmpl.data()), nullptr);
    dir = tmpl;
    current = dir / "current.yaml";
  }
  void TearDown() override { fs::remove_all(dir); }

  fs::path dir;
  fs::path current;
};

TEST_F(Store, CommitMakesTheRecordCurrentAndAddsItToHistory) {
  CalibrationStore store(current);
  const StoreEntry e = store.commit(record(1, "spaam"));
  EXPECT_THAT(e.id, MatchesRegex("[0-9]{8}T[0-9]{6}\\.[0-9]{6}Z-spaam"));
  EXPECT_EQ(e.file, dir / "history" / (e.id + ".yaml"));
  EXPECT_TRUE(same_record(load_calibration_record(current), record(1, "spaam")));
  EXPECT_EQ(read(e.file), read(current)) << "history and current hold the same bytes";

  const StoreListing l = store.list();
  ASSERT_TRUE(l.current.has_value()) << l.current_problem;
  ASSERT_EQ(l.history.size(), 1u);
  EXPECT_EQ(l.history[0].id, e.id);
  EXPECT_TRUE(l.history[0].current);
  EXPECT_EQ(l.history[0].record.rms_px, 0.25);
  EXPECT_EQ(l.history[0].record.camera_id, "v4l2:usb-046d_0825-video-index0");
  EXPECT_TRUE(l.skipped.empty());
}

TEST_F(Store, AnEmptyDateIsTheCommitTime) {
  CalibrationRecord r = record(1);
  r.date.clear();
  const StoreEntry e = CalibrationStore(current).commit(r);
  EXPECT_THAT(e.record.date, MatchesRegex("[0-9]{4}-[0-9]{2}-[0-9]{2}T[0-9:]{8}Z"));
  EXPECT_EQ(load_calibration_record(current).date, e.record.date);
}

TEST_F(Store, NewKeysRoundTripThroughTheStoreBitExactly) {
  CalibrationRecord r = record(3, "spaam");
  Eigen::Matrix<double, 3, 4> P;
  P << 520.1234567891234, -0.1944, 330.9274, -63140.123, 0.000123, 520.6107, 237.5057, 1049.3, 1e-7,
      -2e-9, 1.0, -20.8211;
  r.calibration.P_display_cam = P;
  r.rms_px = 1.0 / 3.0;
  CalibrationStore store(current);
  const StoreEntry e = store.commit(r);
  for (const fs::path& file : {current, e.file}) {
    const CalibrationRecord back = load_calibration_record(file);
    ASSERT_TRUE(back.calibration.P_display_cam.has_value()) << file;
    EXPECT_EQ(*back.calibration.P_display_cam, P) << file;
    EXPECT_EQ(back.rms_px, 1.0 / 3.0) << file;
    EXPECT_EQ(back.camera_id, r.camera_id) << file;
    EXPECT_EQ(back.display_id, r.display_id) << file;
    EXPECT_TRUE(same_record(back, r)) << file;
  }
}

TEST_F(Store, AHandPlacedCurrentFileIsSavedToHistoryBeforeItIsReplaced) {
  // The shipped calibration, comments and all, as the store's current file.
  const std::string shipped = read(kPaperDevice);
  write(current, shipped);
  CalibrationStore store(current);
  EXPECT_EQ(store.list().history.size(), 0u);
  const StoreEntry e = store.commit(record(1));
  const StoreListing l = store.list();
  ASSERT_EQ(l.history.size(), 2u);
  EXPECT_EQ(l.history[0].id, e.id);
  EXPECT_THAT(l.history[1].id, HasSubstr("-paper-table-1"));
  EXPECT_EQ(read(l.history[1].file), shipped) << "saved byte for byte";
  // And it can be brought back exactly.
  store.rollback("previous");
  EXPECT_EQ(read(current), shipped);
}

TEST_F(Store, ListIsNewestFirstAndMarksTheCurrentOneByContent) {
  CalibrationStore store(current);
  const std::string a = store.commit(record(1)).id;
  const std::string b = store.commit(record(2)).id;
  const std::string c = store.commit(record(3)).id;
  StoreListing l = store.list();
  EXPECT_EQ(ids(l.history), (std::vector<std::string>{c, b, a}));
  EXPECT_TRUE(l.history[0].current);
  EXPECT_FALSE(l.history[1].current);
  EXPECT_FALSE(l.history[2].current);

  // The current file written by something else with the content of b: b is current.
  fs::copy_file(dir / "history" / (b + ".yaml"), current, fs::copy_options::overwrite_existing);
  l = store.list();
  EXPECT_FALSE(l.history[0].current);
  EXPECT_TRUE(l.history[1].current);
}

TEST_F(Store, ShowGivesTheStoredBytesOfCurrentPreviousAnIdOrAPrefix) {
  CalibrationStore store(current);
  const StoreEntry a = store.commit(record(1));
  const StoreEntry b = store.commit(record(2));

  const ShownCalibration now = store.show("current");
  EXPECT_EQ(now.text, read(current));
  EXPECT_EQ(now.entry.id, b.id) << "the current file is named by its history id";
  EXPECT_TRUE(now.entry.current);
  EXPECT_EQ(now.entry.record.calibration.scale_factor, record(2).calibration.scale_factor);

  const ShownCalibration prev = store.show("previous");
  EXPECT_EQ(prev.entry.id, a.id);
  EXPECT_EQ(prev.text, read(a.file));
  EXPECT_FALSE(prev.entry.current);

  EXPECT_EQ(store.show(a.id).entry.id, a.id);
  EXPECT_EQ(store.show(a.id.substr(0, a.id.size() - 2)).entry.id, a.id) << "unique prefix";

  try {
    store.show("2");  // both ids begin with the century
    FAIL() << "an ambiguous prefix was accepted";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("is the beginning of 2 ids"));
  }
  try {
    store.show("19990101T000000.000000Z-eye");
    FAIL() << "an unknown id was accepted";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("no calibration \"19990101T000000.000000Z-eye\""));
  }
}

TEST_F(Store, RollbackPreviousUndoesAndIsItselfRecorded) {
  CalibrationStore store(current);
  const StoreEntry a = store.commit(record(1));
  const StoreEntry b = store.commit(record(2));

  const RollbackResult back = store.rollback("previous");
  EXPECT_EQ(back.restored_id, a.id);
  EXPECT_EQ(read(current), read(a.file));
  EXPECT_TRUE(same_record(load_calibration_record(current), record(1)));
  StoreListing l = store.list();
  ASSERT_EQ(l.history.size(), 3u);
  EXPECT_EQ(l.history[0].id, back.recorded.id);
  EXPECT_TRUE(l.history[0].current);
  EXPECT_TRUE(l.history[2].current) << "a, by content";

  // "previous" now means b: a second rollback undoes the first.
  EXPECT_EQ(store.rollback("previous").restored_id, b.id);
  EXPECT_TRUE(same_record(load_calibration_record(current), record(2)));

  // By id, to the oldest.
  EXPECT_EQ(store.rollback(a.id).restored_id, a.id);
  EXPECT_TRUE(same_record(load_calibration_record(current), record(1)));
  EXPECT_THROW(store.rollback("current"), Error);
}

TEST_F(Store, KeepsOnlyTheLastN) {
  CalibrationStore store(current, 3);
  std::vector<std::string> made;
  made.reserve(7);
  for (int i = 0; i < 7; ++i) made.push_back(store.commit(record(i)).id);
  const StoreListing l = store.list();
  EXPECT_EQ(ids(l.history), (std::vector<std::string>{made[6], made[5], made[4]}));
  EXPECT_EQ(names_in(dir / "history").size(), 4u) << "three entries and the lock";
  // The default is ten.
  CalibrationStore ten(dir / "other" / "current.yaml");
  fs::create_directories(dir / "other");
  for (int i = 0; i < 12; ++i) ten.commit(record(i));
  EXPECT_EQ(ten.list().history.size(), CalibrationStore::kDefaultKeep);
  EXPECT_EQ(CalibrationStore::kDefaultKeep, 10u);
}

TEST_F(Store, AnInvalidRecordIsRefusedAndNothingIsWritten) {
  CalibrationStore store(current);
  store.commit(record(1));
  const std::string before = read(current);
  const std::vector<std::string> history_before = names_in(dir / "history");

  CalibrationRecord bad = record(2);
  bad.calibration.scale_factor = -1.0;
  try {
    store.commit(bad);
    FAIL() << "an invalid calibration was committed";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), StartsWith(current.string() + ": scale_factor: expected a number > 0"));
  }
  bad = record(2);
  bad.calibration.P_display_cam = Eigen::Matrix<double, 3, 4>::Zero();
  EXPECT_THROW(store.commit(bad), Error);
  bad = record(2);
  bad.method.clear();
  EXPECT_THROW(store.commit(bad), Error);

  EXPECT_EQ(read(current), before);
  EXPECT_EQ(names_in(dir / "history"), history_before);
}

TEST_F(Store, CorruptTruncatedAndIncompatibleEntriesAreSkippedReportedAndNeverRestored) {
  CalibrationStore store(current);
  const StoreEntry a = store.commit(record(1));
  const StoreEntry b = store.commit(record(2));
  const std::string good = read(b.file);
  const std::string current_before = read(current);
  const fs::path h = dir / "history";
  // Newer names than b's, so that "previous" would pick them if they were not refused.
  write(h / "20990101T000000.000001Z-eye.yaml", good.substr(0, good.size() / 2));  // truncated
  write(h / "20990101T000000.000002Z-eye.yaml",
        std::string(good).replace(good.find("schema_version: 1"), 17, "schema_version: 99"));
  write(h / "20990101T000000.000003Z-eye.yaml", "%YAML:1.0\n---\n{{{{ not: [ yaml\n");
  write(h / "notes.txt", "someone's notes");

  const StoreListing l = store.list();
  EXPECT_EQ(ids(l.history), (std::vector<std::string>{b.id, a.id}));
  ASSERT_EQ(l.skipped.size(), 4u);
  std::string all;
  for (const SkippedEntry& s : l.skipped) {
    EXPECT_THAT(s.message, StartsWith(s.file.string() + ": "));
    all += s.message + "\n";
  }
  EXPECT_THAT(all, HasSubstr("schema_version: unknown version 99 (this ostd reads version 1)"));
  EXPECT_THAT(all, HasSubstr("notes.txt: not a history entry"));

  for (const std::string bad : {"20990101T000000.000001Z-eye", "20990101T000000.000002Z-eye",
                                "20990101T000000.000003Z-eye"}) {
    try {
      store.rollback(bad);
      FAIL() << "rolled back to " << bad;
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), StartsWith((h / (bad + ".yaml")).string() + ": ")) << e.what();
    }
    EXPECT_THROW(store.show(bad), Error);
    EXPECT_EQ(read(current), current_before);
  }
  EXPECT_EQ(store.rollback("previous").restored_id, a.id) << "the newest readable other one";
}

TEST_F(Store, ACorruptCurrentFileIsReportedAndPreviousRestoresTheNewestGoodOne) {
  CalibrationStore store(current);
  store.commit(record(1));
  const StoreEntry b = store.commit(record(2));
  write(current, read(current).substr(0, 200));  // cut short by a failed copy
  const StoreListing l = store.list();
  EXPECT_FALSE(l.current.has_value());
  EXPECT_THAT(l.current_problem, StartsWith(current.string() + ": "));
  EXPECT_EQ(l.history.size(), 2u);
  EXPECT_THROW(store.show("current"), Error);

  EXPECT_EQ(store.rollback("previous").restored_id, b.id);
  EXPECT_EQ(load_calibration(current).scale_factor, record(2).calibration.scale_factor);
  EXPECT_EQ(store.list().history.size(), 3u) << "the corrupt file was not archived";
}

TEST_F(Store, AClockBehindTheNewestEntryStillNamesNewEntriesNewest) {
  // A box that booted without network time: its clock is before the history's newest.
  CalibrationStore store(current, 2);
  const fs::path future = dir / "history" / "20990101T000000.000000Z-eye.yaml";
  fs::create_directories(future.parent_path());
  save_calibration_record(future, record(1));
  const StoreEntry e = store.commit(record(2));
  EXPECT_GT(e.id, future.filename().string().substr(0, 27));
  EXPECT_THAT(e.id, StartsWith("20990101T000000.000001Z"));
  const StoreEntry f = store.commit(record(3));
  // keep = 2: the oldest by name went, the two just made stayed.
  EXPECT_EQ(ids(store.list().history), (std::vector<std::string>{f.id, e.id}));
}

TEST_F(Store, LeftoverTemporaryFilesAreIgnoredAndRemovedByTheNextCommit) {
  CalibrationStore store(current);
  store.commit(record(1));
  write(dir / ".current.yaml.tmp-AbC123", "%YAML:1.0\nhalf a fi");
  write(dir / "history" / ".20260101T000000.000000Z-eye.yaml.tmp-XyZ789", "%YAML:1.0\nha");
  const StoreListing l = store.list();
  EXPECT_TRUE(l.skipped.empty()) << "temporary files are not history entries";
  EXPECT_EQ(l.history.size(), 1u);
  store.commit(record(2));
  for (const fs::path& d : {dir, dir / "history"}) {
    for (const std::string& name : names_in(d)) EXPECT_THAT(name, Not(HasSubstr(".tmp-"))) << d;
  }
}

TEST_F(Store, LeftoversOfKilledWritersAreRemovedWhenNoWriterHoldsTheStore) {
  CalibrationStore store(current);
  store.commit(record(1));
  const fs::path in_folder = dir / ".current.yaml.tmp-AbC123";
  const fs::path in_history = dir / "history" / ".20260101T000000.000000Z-eye.yaml.tmp-XyZ789";
  write(in_folder, "%YAML:1.0\nhalf a fi");
  write(in_history, "%YAML:1.0\nha");
  write(dir / ".other.yaml.tmp-Keep12", "another file's temporary: not this store's");
  {
    // A writer holding the store is using its temporary files: they stay.
    const int fd = ::open((dir / "history" / ".lock").c_str(), O_RDWR);
    ASSERT_GE(fd, 0);
    ASSERT_EQ(::flock(fd, LOCK_EX), 0);
    EXPECT_TRUE(store.remove_leftovers().empty());
    EXPECT_TRUE(fs::exists(in_folder));
    ::close(fd);
  }
  std::vector<fs::path> removed = store.remove_leftovers();
  std::sort(removed.begin(), removed.end());
  EXPECT_EQ(removed, (std::vector<fs::path>{in_folder, in_history}));
  EXPECT_FALSE(fs::exists(in_folder));
  EXPECT_FALSE(fs::exists(in_history));
  EXPECT_TRUE(fs::exists(dir / ".other.yaml.tmp-Keep12"));
  EXPECT_TRUE(store.remove_leftovers().empty());
  EXPECT_EQ(store.list().history.size(), 1u);
}

// A history file nested 40 000 levels deep crashed `calibration list` and every start of
// the daemon; it is one skipped entry with its line, and the good entries stay usable.
TEST_F(Store, ADeeplyNestedHistoryFileIsSkippedWithItsLine) {
  CalibrationStore store(current);
  store.commit(record(1));
  const fs::path deep = dir / "history" / "20200101T000000.000000Z-deep.yaml";
  write(deep, "%YAML:1.0\n---\nx: " + std::string(40000, '[') + "\n");
  const StoreListing l = store.list();
  ASSERT_EQ(l.skipped.size(), 1u);
  EXPECT_THAT(l.skipped[0].message, StartsWith(deep.string() + ":3: nested more than 16 levels"));
  EXPECT_EQ(l.history.size(), 1u);
  EXPECT_THROW(store.rollback("20200101"), Error);
}

TEST_F(Store, AMissingFolderIsAClearError) {
  CalibrationStore store(dir / "nowhere" / "current.yaml");
  try {
    store.commit(record(1));
    FAIL() << "committed into a folder that does not exist";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("does not exist"));
  }
  EXPECT_THROW(store.rollback("previous"), Error);
  const StoreListing l = store.list();
  EXPECT_FALSE(l.current.has_value());
  EXPECT_THAT(l.current_problem, HasSubstr("No such file or directory"));
}

// The property the store exists for. A child commits calibrations in a loop and is
// killed with SIGKILL after a random delay spread over a few commits' time, so that the
// kill lands in every phase: writing or syncing the history entry, renaming it, writing
// the current file, pruning. After every kill the current file loads and holds one of the
// committed calibrations, and every history file that is visible loads too.
TEST_F(Store, KillingTheWriterAtAnyPointNeverLeavesAnUnreadableCalibration) {
  constexpr int kCandidates = 8;
  constexpr std::size_t kKeep = 3;
  std::vector<CalibrationRecord> candidates;
  candidates.reserve(kCandidates);
  for (int i = 0; i < kCandidates; ++i) candidates.push_back(record(i, "kill-test"));
  CalibrationStore store(current, kKeep);
  store.commit(candidates[0]);

  // How long one commit takes here sets the spread of the kill delays.
  const auto t0 = std::chrono::steady_clock::now();
  constexpr int kTimed = 10;
  for (int i = 0; i < kTimed; ++i)
    store.commit(candidates[static_cast<std::size_t>(i % kCandidates)]);
  const auto commit_us =
      std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now() - t0)
          .count() /
      kTimed;
  std::mt19937 rng(12345);
  // Up to four commits' time after the fork, plus the fork itself.
  std::uniform_int_distribution<long> delay_us(0, 4 * std::max<long>(commit_us, 50) + 500);

  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(6);
  int kills = 0;
  int saw_temporary = 0;
  while (kills < 300 && std::chrono::steady_clock::now() < deadline) {
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      // Only async-signal-safe exits from here: never back into the test framework.
      try {
        CalibrationStore writer(current, kKeep);
        for (std::size_t k = static_cast<std::size_t>(kills);; ++k) {
          writer.commit(candidates[k % kCandidates]);
        }
      } catch (...) {
        ::_exit(3);
      }
    }
    std::this_thread::sleep_for(std::chrono::microseconds(delay_us(rng)));
    ::kill(child, SIGKILL);
    int status = 0;
    ASSERT_EQ(::waitpid(child, &status, 0), child);
    ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL)
        << "the writer stopped by itself (status " << status << ") after " << kills << " kills";
    ++kills;

    CalibrationRecord now;
    ASSERT_NO_THROW(now = load_calibration_record(current)) << "after kill " << kills;
    EXPECT_TRUE(std::any_of(candidates.begin(), candidates.end(),
                            [&](const CalibrationRecord& c) { return same_record(c, now); }))
        << "after kill " << kills << ": the current file holds none of the committed ones";
    const StoreListing l = store.list();
    ASSERT_TRUE(l.skipped.empty()) << (l.skipped.empty() ? "" : l.skipped.front().message);
    ASSERT_FALSE(l.history.empty());
    for (const fs::path& d : {dir, dir / "history"}) {
      for (const std::string& name : names_in(d))
        saw_temporary += name.find(".tmp-") != std::string::npos;
    }
  }
  EXPECT_GE(kills, 20) << "too few kills to mean anything";
  RecordProperty("kills", kills);
  RecordProperty("temporary_files_left_by_kills", saw_temporary);

  // The next commit cleans up after the killed writers.
  store.commit(candidates[1]);
  for (const fs::path& d : {dir, dir / "history"}) {
    for (const std::string& name : names_in(d)) EXPECT_THAT(name, Not(HasSubstr(".tmp-")));
  }
  EXPECT_LE(store.list().history.size(), kKeep);
  EXPECT_TRUE(same_record(load_calibration_record(current), candidates[1]));
}

}  // namespace
}  // namespace ostd::calibration
