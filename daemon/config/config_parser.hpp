#pragma once
// Reading and checking the daemon's configuration: config/ostd.toml → Config. The box is
// configured by pushing files to it over SSH, so a bad file is the most likely way it
// fails to start; the parser therefore checks every key and reports every problem it
// finds in one pass, each as FILE:LINE with the full key and what was expected, so that
// one look at the journal is enough to fix the file. The key reference is
// config/README.md. The case file the config names has its own parser (case_parser.hpp),
// included here because every reader of a config reads its case too.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "daemon/config/case_parser.hpp"
#include "daemon/config/config.hpp"
#include "daemon/config/diagnostic.hpp"
#include "daemon/config/placement.hpp"

namespace ostd::config {

// A config file is a few KiB; anything larger is the wrong file, and is refused before
// it is read (so is anything that is not a regular file: see bounded_file.hpp).
inline constexpr std::uintmax_t kMaxConfigBytes = 1 << 20;

// Keys left out take the defaults of config.hpp. `calibration` and `case` (given or
// default) resolve against the folder of `file`; display.png is kept exactly as written,
// i.e. relative to the daemon's working directory, because it names an output, not part
// of the configuration.
Parsed<Config> parse_config_file(const std::filesystem::path& file);
// The same for text already in memory; file_for_messages names it in diagnostics and is
// the base for relative paths.
Parsed<Config> parse_config_text(std::string_view text,
                                 const std::filesystem::path& file_for_messages);

// What is wrong with the form of a camera source URI (camera.source, or `--input`),
// empty when nothing is. Whether the device or folder exists is for the capture layer to
// say when it opens it, since a camera may be plugged in later.
std::string camera_source_problem(std::string_view uri);
inline constexpr std::string_view kCameraSourceForms =
    "sim:, v4l2:/dev/videoN, libcamera:[CAMERA], images:DIR or video:FILE";

// Every key parse_config_file accepts, tables included, as full keys in file order:
// "calibration", "case", "camera", "camera.source", ... The shipped config/ostd.toml
// and config/README.md are tested against this list, so neither can fall behind.
std::vector<std::string> known_config_keys();

// How many markers an OpenCV predefined ArUco dictionary holds (its ids are 0..size-1),
// by the name written in tracking.dictionary; std::nullopt for a name OpenCV lacks.
std::optional<int> aruco_dictionary_size(std::string_view name);

}  // namespace ostd::config
