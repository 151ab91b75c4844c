#include "daemon/commands/calibration_commands.hpp"

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "daemon/calibration/calibration_store.hpp"
#include "daemon/common/error.hpp"
#include "daemon/runtime/session.hpp"

namespace ostd::commands {
namespace {

namespace fs = std::filesystem;
using calibration::CalibrationStore;
using calibration::StoreEntry;

calibration::CalibrationStore open_store(const fs::path& config_file) {
  return CalibrationStore(runtime::load_config(config_file).calibration_file);
}

std::string rms_text(const std::optional<double>& rms) {
  if (!rms) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f", *rms);
  return buf;
}

// Columns padded to their widest cell, so that a person can read the table and a script
// can split it on whitespace (no cell holds a space: ids, dates and methods do not).
void print_table(std::ostream& out, const std::vector<std::array<std::string, 7>>& rows) {
  std::array<std::size_t, 7> width{};
  for (const auto& row : rows) {
    for (std::size_t i = 0; i < row.size(); ++i) width[i] = std::max(width[i], row[i].size());
  }
  for (const auto& row : rows) {
    std::string line;
    for (std::size_t i = 0; i < row.size(); ++i) {
      line += row[i];
      if (i + 1 < row.size()) line += std::string(width[i] - row[i].size() + 2, ' ');
    }
    while (!line.empty() && line.back() == ' ') line.pop_back();
    out << line << '\n';
  }
}

std::array<std::string, 7> row_of(const StoreEntry& e) {
  const calibration::CalibrationRecord& r = e.record;
  return {e.current ? "*" : "", e.id,        r.date,      r.method,
          rms_text(r.rms_px),   r.camera_id, r.display_id};
}

int list_command(const fs::path& config) {
  const CalibrationStore store = open_store(config);
  const calibration::StoreListing listing = store.list();
  std::cout << "current: " << listing.current_file.string() << '\n'
            << "history: " << store.history_dir().string() << '\n';
  std::vector<std::array<std::string, 7>> rows;
  rows.push_back({"", "ID", "DATE", "METHOD", "RMS_PX", "CAMERA_ID", "DISPLAY_ID"});
  const bool current_in_history = std::any_of(listing.history.begin(), listing.history.end(),
                                              [](const StoreEntry& e) { return e.current; });
  if (listing.current && !current_in_history) {
    rows.push_back(row_of({"current", listing.current_file, *listing.current, true}));
  }
  for (const StoreEntry& e : listing.history) rows.push_back(row_of(e));
  print_table(std::cout, rows);
  std::cout << std::flush;

  for (const calibration::SkippedEntry& s : listing.skipped) {
    std::cerr << "ostd calibration list: skipped " << s.message << std::endl;
  }
  if (!listing.current) {
    std::cerr << "ostd calibration list: the current calibration is refused: "
              << listing.current_problem
              << " (ostd calibration rollback previous restores the newest good one)" << std::endl;
    return 1;
  }
  return 0;
}

int show_command(const fs::path& config, const std::string& which) {
  const calibration::ShownCalibration shown = open_store(config).show(which);
  // The file exactly as stored: a person reads every value, a script can save it.
  std::cout << shown.text << std::flush;
  return 0;
}

int rollback_command(const fs::path& config, const std::string& which) {
  CalibrationStore store = open_store(config);
  const calibration::RollbackResult r = store.rollback(which);
  std::cout << "ostd: calibration rolled back to " << r.restored_id << " (method "
            << r.recorded.record.method << ", date " << r.recorded.record.date
            << "): " << store.current_file().string() << " replaced, recorded as " << r.recorded.id
            << std::endl;
  return 0;
}

// Runs one subcommand, turning every failure into its message and status 1.
template <class F>
int guarded(const std::string& name, F&& body) {
  try {
    return body();
  } catch (const std::exception& e) {
    std::cerr << "ostd calibration " << name << ": " << e.what() << std::endl;
  }
  return 1;
}

}  // namespace

void add_calibration_commands(CLI::App& app, int& status) {
  // The options' storage must live as long as `app`; the callbacks own it.
  struct Args {
    std::string config = runtime::default_config_path().string();
    std::string which;
  };
  CLI::App* calibration = app.add_subcommand(
      "calibration", "The calibration store: list, show and roll back calibrations");
  calibration->require_subcommand(1);

  const auto config_option = [](CLI::App* sub, const std::shared_ptr<Args>& args) {
    sub->add_option("--config", args->config,
                    "Configuration file; the store is the folder of its calibration file")
        ->capture_default_str();
  };

  auto list_args = std::make_shared<Args>();
  CLI::App* list = calibration->add_subcommand(
      "list", "List the current calibration and the history, newest first (* = current)");
  config_option(list, list_args);
  list->callback([list_args, &status] {
    status = guarded("list", [&] { return list_command(list_args->config); });
  });

  auto show_args = std::make_shared<Args>();
  show_args->which = "current";
  CLI::App* show = calibration->add_subcommand(
      "show", "Print a calibration file as stored: the current one, or a history entry");
  config_option(show, show_args);
  show->add_option("ID", show_args->which,
                   "current, previous, a history id or an unambiguous beginning of one")
      ->capture_default_str();
  show->callback([show_args, &status] {
    status = guarded("show", [&] { return show_command(show_args->config, show_args->which); });
  });

  auto rollback_args = std::make_shared<Args>();
  CLI::App* rollback = calibration->add_subcommand(
      "rollback", "Make a history entry the current calibration again (recorded in history)");
  config_option(rollback, rollback_args);
  rollback
      ->add_option("ID", rollback_args->which,
                   "previous, a history id or an unambiguous beginning of one")
      ->required();
  rollback->callback([rollback_args, &status] {
    status = guarded("rollback",
                     [&] { return rollback_command(rollback_args->config, rollback_args->which); });
  });
}

}  // namespace ostd::commands
