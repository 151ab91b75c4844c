// `ostd calibration list | show | rollback` as main.cpp registers them: a CLI::App with
// add_calibration_commands, parsed from argv, with stdout and stderr captured.
#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <CLI/CLI.hpp>

#include "daemon/calibration/calibration_store.hpp"
#include "daemon/commands/calibration_commands.hpp"
#include "tests/calibration/file_helpers.hpp"

namespace ostd::commands {
namespace {

namespace fs = std::filesystem;
using ::testing::ContainsRegex;
using ::testing::HasSubstr;
using ::testing::MatchesRegex;
using ::testing::Not;
using ::testing::StartsWith;

using calibration::test::read;
using calibration::test::write;

struct CommandResult {
  int status = -1;
  std::string out, err;
};

// Parses `args` (after the program name) as main does, with std::cout and std::cerr
// captured; a CLI11 parse error is status 2, as main maps it.
CommandResult run(const std::vector<std::string>& args) {
  CLI::App app{"ostd"};
  app.require_subcommand(1);
  CommandResult r;
  add_calibration_commands(app, r.status);
  std::vector<std::string> storage = {"ostd"};
  storage.insert(storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  argv.reserve(storage.size());
  for (std::string& s : storage) argv.push_back(s.data());

  std::ostringstream out, err;
  std::streambuf* old_out = std::cout.rdbuf(out.rdbuf());
  std::streambuf* old_err = std::cerr.rdbuf(err.rdbuf());
  try {
    app.parse(static_cast<int>(argv.size()), argv.data());
  } catch (const CLI::ParseError& e) {
    r.status = app.exit(e) == 0 ? 0 : 2;
  }
  std::cout.rdbuf(old_out);
  std::cerr.rdbuf(old_err);
  r.out = out.str();
  r.err = err.str();
  return r;
}

calibration::CalibrationRecord record(int n) {
  calibration::CalibrationRecord r;
  r.calibration.camera = {520.7812, 520.6107, 330.9274, 237.5057, -0.1944};
  r.calibration.scale_factor = 1.0 + n;
  r.method = n % 2 == 0 ? "eye" : "spaam";
  r.date = "2026-01-1" + std::to_string(n) + "T08:00:00Z";
  r.camera_id = "v4l2:usb-046d_0825-video-index0";
  r.display_id = "kopin-lcos-430x240";
  if (n > 0) r.rms_px = 0.5 * n;
  return r;
}

class CalibrationCommands : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = (fs::temp_directory_path() / "ostd-calibration-cli-XXXXXX").string();
    ASSERT_NE(mkdtemp(tmpl.data()), nullptr);
    dir = tmpl;
    fs::create_directories(dir / "calibration");
    current = dir / "calibration" / "current.yaml";
    config = dir / "ostd.toml";
    write(config, "calibration = \"calibration/current.yaml\"\n");
  }
  void TearDown() override { fs::remove_all(dir); }

  fs::path dir, current, config;
};

TEST_F(CalibrationCommands, ListPrintsTheHistoryNewestFirstWithTheCurrentOneMarked) {
  calibration::CalibrationStore store(current);
  const std::string a = store.commit(record(1)).id;
  const std::string b = store.commit(record(2)).id;
  const CommandResult r = run({"calibration", "list", "--config", config.string()});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err, "");
  std::istringstream lines(r.out);
  std::string line;
  std::vector<std::string> all;
  while (std::getline(lines, line)) all.push_back(line);
  ASSERT_EQ(all.size(), 5u) << r.out;
  EXPECT_EQ(all[0], "current: " + current.string());
  EXPECT_EQ(all[1], "history: " + (dir / "calibration" / "history").string());
  EXPECT_THAT(all[2], MatchesRegex(" +ID +DATE +METHOD +RMS_PX +CAMERA_ID +DISPLAY_ID"));
  EXPECT_THAT(all[3], MatchesRegex("\\* +" + b +
                                   " +2026-01-12T08:00:00Z +eye +1\\.000 +"
                                   "v4l2:usb-046d_0825-video-index0 +kopin-lcos-430x240"));
  EXPECT_THAT(all[4], MatchesRegex(" +" + a + " +2026-01-11T08:00:00Z +spaam +0\\.500 .*"));
}

TEST_F(CalibrationCommands, ListShowsACurrentFileThatIsNotInHistoryYet) {
  fs::copy_file(fs::path(OSTD_SOURCE_DIR) / "config/calibration/paper-device.yaml", current);
  const CommandResult r = run({"calibration", "list", "--config", config.string()});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_THAT(r.out, ContainsRegex("\n\\* +current +2026-12-14 +paper-table-1 +- +logitech-c905 +"
                                   "kopin-lcos-430x240\n"));
}

TEST_F(CalibrationCommands, ListReportsUnreadableEntriesAndFailsOnARefusedCurrentFile) {
  calibration::CalibrationStore store(current);
  store.commit(record(1));
  const fs::path broken = dir / "calibration" / "history" / "20990101T000000.000000Z-eye.yaml";
  write(broken, "%YAML:1.0\nschema_version: 99\n");
  CommandResult r = run({"calibration", "list", "--config", config.string()});
  EXPECT_EQ(r.status, 0) << "an unreadable history entry is reported, not fatal";
  EXPECT_THAT(r.err, StartsWith("ostd calibration list: skipped " + broken.string() +
                                ": schema_version: unknown version 99"));
  EXPECT_THAT(r.out, Not(HasSubstr("20990101")));

  write(current, "%YAML:1.0\n---\nschema_version: 1\nmethod: \"cut\"\n");
  r = run({"calibration", "list", "--config", config.string()});
  EXPECT_EQ(r.status, 1);
  EXPECT_THAT(r.err, HasSubstr("the current calibration is refused: " + current.string() +
                               ": date: missing key"));
  EXPECT_THAT(r.err, HasSubstr("rollback previous"));
  EXPECT_THAT(r.out, HasSubstr("spaam")) << "the history is still listed";
}

TEST_F(CalibrationCommands, ShowPrintsTheFileAsStored) {
  calibration::CalibrationStore store(current);
  const calibration::StoreEntry a = store.commit(record(1));
  store.commit(record(2));
  CommandResult r = run({"calibration", "show", "--config", config.string()});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out, read(current));
  r = run({"calibration", "show", a.id, "--config", config.string()});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out, read(a.file));
  r = run({"calibration", "show", "previous", "--config", config.string()});
  EXPECT_EQ(r.out, read(a.file));

  r = run({"calibration", "show", "nonsense", "--config", config.string()});
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(r.out, "");
  EXPECT_THAT(r.err, StartsWith("ostd calibration show: "));
  EXPECT_THAT(r.err, HasSubstr("no calibration \"nonsense\""));
}

TEST_F(CalibrationCommands, RollbackRestoresAndSaysWhat) {
  calibration::CalibrationStore store(current);
  const calibration::StoreEntry a = store.commit(record(1));
  store.commit(record(2));
  const CommandResult r = run({"calibration", "rollback", "previous", "--config", config.string()});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_THAT(r.out, MatchesRegex("ostd: calibration rolled back to " + a.id +
                                  " \\(method spaam, date 2026-01-11T08:00:00Z\\): " +
                                  current.string() + " replaced, recorded as [0-9T.Z]+-spaam\n"));
  EXPECT_EQ(read(current), read(a.file));

  const CommandResult bad =
      run({"calibration", "rollback", "20990101", "--config", config.string()});
  EXPECT_EQ(bad.status, 1);
  EXPECT_THAT(bad.err, StartsWith("ostd calibration rollback: "));
  EXPECT_EQ(read(current), read(a.file));
}

TEST_F(CalibrationCommands, UsageAndConfigurationErrors) {
  EXPECT_EQ(run({"calibration"}).status, 2) << "a subcommand is required";
  EXPECT_EQ(run({"calibration", "rollback", "--config", config.string()}).status, 2)
      << "rollback needs an id";
  const CommandResult help = run({"calibration", "list", "--help"});
  EXPECT_EQ(help.status, 0);

  const CommandResult missing =
      run({"calibration", "list", "--config", (dir / "nowhere.toml").string()});
  EXPECT_EQ(missing.status, 1);
  EXPECT_THAT(missing.err, HasSubstr((dir / "nowhere.toml").string()));

  // A config whose calibration folder has no history: nothing to roll back to.
  const CommandResult none =
      run({"calibration", "rollback", "previous", "--config", config.string()});
  EXPECT_EQ(none.status, 1);
  EXPECT_THAT(none.err, HasSubstr("nothing to roll back to"));
}

}  // namespace
}  // namespace ostd::commands
