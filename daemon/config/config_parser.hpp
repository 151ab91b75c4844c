#pragma once
// Reading and checking the daemon's TOML files: config/ostd.toml → Config and a case
// file → Case. The box is configured by pushing files to it over SSH, so a bad file is
// the most likely way it fails to start; these parsers therefore check every key and
// report every problem they find in one pass, each as FILE:LINE with the full key and
// what was expected, so that one look at the journal is enough to fix the file.
// The key reference is config/README.md.
#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "daemon/config/case.hpp"
#include "daemon/config/config.hpp"

namespace ostd::config {

struct Diagnostic {
  std::filesystem::path file;
  int line = 0;  // 1-based; 0 = about the file as a whole (unreadable, nothing in it)
  std::string message;
  // "FILE:LINE: message", or "FILE: message" when line is 0, as compilers print them.
  std::string to_string() const;
};

// value is set exactly when problems is empty: a half-checked configuration is never
// handed to the rest of the daemon.
template <class T>
struct Parsed {
  std::optional<T> value;
  std::vector<Diagnostic> problems;  // in the order of their lines in the file
};

// Keys left out take the defaults of config.hpp. `calibration` and `case` (given or
// default) resolve against the folder of `file`; display.png is kept exactly as written,
// i.e. relative to the daemon's working directory, because it names an output, not part
// of the configuration.
Parsed<Config> parse_config_file(const std::filesystem::path& file);
// The same for text already in memory; file_for_messages names it in diagnostics and is
// the base for relative paths.
Parsed<Config> parse_config_text(std::string_view text,
                                 const std::filesystem::path& file_for_messages);

// Mesh paths resolve against the case file's folder and must name existing files. With a
// dictionary name (tracking.dictionary) the ids of the case's [[marker]] layout are
// checked against its size too.
Parsed<Case> parse_case_file(const std::filesystem::path& file, std::string_view dictionary = {});
Parsed<Case> parse_case_text(std::string_view text, const std::filesystem::path& file_for_messages,
                             std::string_view dictionary = {});

// Every key parse_config_file accepts, tables included, as full keys in file order:
// "calibration", "case", "camera", "camera.source", ... The shipped config/ostd.toml
// and config/README.md are tested against this list, so neither can fall behind.
std::vector<std::string> known_config_keys();

// How many markers an OpenCV predefined ArUco dictionary holds (its ids are 0..size-1),
// by the name written in tracking.dictionary; std::nullopt for a name OpenCV lacks.
std::optional<int> aruco_dictionary_size(std::string_view name);

// A case object's placement: T = Trans(position) · Rz · Ry · Rx, i.e. rotate about x,
// then y, then z (degrees), then translate (millimetres). Row-major 4×4, the layout of
// CaseObject::T_marker_object.
std::array<double, 16> marker_from_object(const std::array<double, 3>& position_mm,
                                          const std::array<double, 3>& rotation_deg);

}  // namespace ostd::config
