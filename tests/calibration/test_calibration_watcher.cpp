// The frame loop's side of hot reload, without a daemon: when the watcher says the
// calibration file changed, and what the reloader does with the new file.
#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "daemon/calibration/calibration_file.hpp"
#include "daemon/runtime/calibration_watcher.hpp"

namespace ostd::runtime {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

void write(const fs::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out << text;
}

model::Calibration valid() {
  model::Calibration c;
  c.camera = {520.7812, 520.6107, 330.9274, 237.5057, -0.1944};
  c.T_eye_cam(0, 3) = -121.241;
  c.scale_factor = 4.71428;
  return c;
}

class Watcher : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = (fs::temp_directory_path() / "ostd-watcher-test-XXXXXX").string();
    ASSERT_NE(mkdtemp(tmpl.data()), nullptr);
    dir = tmpl;
    file = dir / "current.yaml";
    calibration::save_calibration(file, valid(), "eye");
  }
  void TearDown() override { fs::remove_all(dir); }

  fs::path dir, file;
};

TEST_F(Watcher, SeesRenamesAndInPlaceWritesOfItsFileOnly) {
  CalibrationWatcher watcher(file);
  EXPECT_FALSE(watcher.changed());
  calibration::save_calibration(file, valid(), "eye");  // temporary file + rename
  EXPECT_TRUE(watcher.changed());
  EXPECT_FALSE(watcher.changed()) << "once per change";
  write(file, "%YAML:1.0\n");  // in place, closed
  EXPECT_TRUE(watcher.changed());
  write(dir / "other.yaml", "x");  // a neighbour
  calibration::save_calibration(dir / "other.yaml", valid(), "eye");
  EXPECT_FALSE(watcher.changed());
}

TEST_F(Watcher, ReloaderTakesANewCalibrationAndRebuildsTheTrackerOnlyForNewIntrinsics) {
  std::ostringstream log;
  CalibrationReloader reloader(file, config::TrackingConfig{}, log);
  const model::Calibration in_use = valid();
  EXPECT_FALSE(reloader.poll(in_use).has_value()) << "the file still holds what is in use";
  EXPECT_EQ(log.str(), "");

  model::Calibration scaled = valid();
  scaled.scale_factor = 2.5;
  calibration::save_calibration(file, scaled, "eye");
  std::optional<CalibrationUpdate> update = reloader.poll(in_use);
  ASSERT_TRUE(update.has_value()) << log.str();
  EXPECT_EQ(update->calibration.scale_factor, 2.5);
  EXPECT_EQ(update->tracker, nullptr) << "same intrinsics: the running tracker stays";
  EXPECT_THAT(log.str(), HasSubstr("ostd: calibration reloaded from " + file.string() +
                                   " (method eye, date "));

  model::Calibration other_camera = scaled;
  other_camera.camera.fx = 530.0;
  calibration::save_calibration(file, other_camera, "camera");
  update = reloader.poll(scaled);
  ASSERT_TRUE(update.has_value()) << log.str();
  EXPECT_NE(update->tracker, nullptr) << "new intrinsics: a new tracker";
  EXPECT_FALSE(reloader.poll(other_camera).has_value()) << "nothing changed since";
}

TEST_F(Watcher, ReloaderRefusesBadAndMismatchedFilesAndSaysSo) {
  std::ostringstream log;
  CalibrationReloader reloader(file, config::TrackingConfig{}, log);
  const model::Calibration in_use = valid();
  EXPECT_FALSE(reloader.poll(in_use).has_value());

  write(file, "%YAML:1.0\n---\nschema_version: 99\n");
  EXPECT_FALSE(reloader.poll(in_use).has_value());
  EXPECT_EQ(log.str(), "ostd: calibration " + file.string() +
                           " refused: schema_version: unknown version 99 (this ostd reads "
                           "version 1); keeping the previous one\n");

  log.str("");
  model::Calibration other_display = valid();
  other_display.display_width = 800;
  calibration::save_calibration(file, other_display, "eye");
  EXPECT_FALSE(reloader.poll(in_use).has_value());
  EXPECT_THAT(log.str(), HasSubstr("refused: display_width × display_height: made for 800×240 "
                                   "but the display is 430×240; keeping the previous one"));

  // The good file back after refusals: said, though it is what is in use.
  log.str("");
  calibration::save_calibration(file, valid(), "eye");
  EXPECT_TRUE(reloader.poll(in_use).has_value());
  EXPECT_THAT(log.str(), HasSubstr("ostd: calibration reloaded from "));
}

// The folder of the calibration replaced under the watcher: renamed away and made again,
// or replaced by another folder renamed over it. The watcher follows the path.
TEST_F(Watcher, FollowsThePathWhenItsFolderIsRenamedAwayAndMadeAgain) {
  const fs::path store = dir / "store", moved = dir / "moved";
  fs::create_directory(store);
  const fs::path current = store / "current.yaml";
  calibration::save_calibration(current, valid(), "eye");
  CalibrationWatcher watcher(current);
  EXPECT_FALSE(watcher.changed());

  fs::rename(store, moved);
  EXPECT_FALSE(watcher.changed()) << "no file at the path: nothing to reload";
  fs::create_directory(store);
  EXPECT_FALSE(watcher.changed()) << "a new, empty folder: still nothing";
  calibration::save_calibration(current, valid(), "eye");
  EXPECT_TRUE(watcher.changed()) << "the new folder is watched";
  EXPECT_FALSE(watcher.changed());

  calibration::save_calibration(moved / "current.yaml", valid(), "eye");
  EXPECT_FALSE(watcher.changed()) << "the old folder, wherever it went, is not the path";
  write(current, "%YAML:1.0\n");
  EXPECT_TRUE(watcher.changed());
}

TEST_F(Watcher, FollowsThePathWhenAnotherFolderIsRenamedOverIt) {
  const fs::path store = dir / "store", staging = dir / "staging";
  fs::create_directory(store);
  fs::create_directory(staging);
  const fs::path current = store / "current.yaml";
  calibration::save_calibration(current, valid(), "eye");
  calibration::save_calibration(staging / "current.yaml", valid(), "spaam");
  CalibrationWatcher watcher(current);
  EXPECT_FALSE(watcher.changed());

  fs::rename(store, dir / "old");
  fs::rename(staging, store);  // a whole configuration folder pushed and swapped in
  EXPECT_TRUE(watcher.changed());
  write(current, "%YAML:1.0\n");
  EXPECT_TRUE(watcher.changed()) << "writes into the swapped-in folder are seen";
  fs::remove_all(store);
  EXPECT_FALSE(watcher.changed()) << "removed: nothing to reload";
  fs::create_directory(store);
  calibration::save_calibration(current, valid(), "eye");
  EXPECT_TRUE(watcher.changed());
}

TEST_F(Watcher, TheReloaderRemovesTemporaryFilesOfKilledWritersWhenTheDaemonStarts) {
  write(dir / ".current.yaml.tmp-AbC123", "%YAML:1.0\nhalf a fi");
  std::ostringstream log;
  const CalibrationReloader reloader(file, config::TrackingConfig{}, log);
  EXPECT_FALSE(fs::exists(dir / ".current.yaml.tmp-AbC123"));
  EXPECT_EQ(log.str(), "ostd: removed " + (dir / ".current.yaml.tmp-AbC123").string() +
                           ", left by a calibration writer that was stopped\n");
}

TEST_F(Watcher, ARefusalAtALineOfTheFileSaysTheLine) {
  std::ostringstream log;
  CalibrationReloader reloader(file, config::TrackingConfig{}, log);
  EXPECT_FALSE(reloader.poll(valid()).has_value());
  write(file, "%YAML:1.0\n---\nx: " + std::string(40000, '[') + "\n");
  EXPECT_FALSE(reloader.poll(valid()).has_value());
  EXPECT_EQ(log.str(), "ostd: calibration " + file.string() +
                           " refused: line 3: nested more than 16 levels deep (a calibration is "
                           "four); refused before parsing; keeping the previous one\n");
}

}  // namespace
}  // namespace ostd::runtime
