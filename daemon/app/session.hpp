#pragma once
// Everything a subcommand needs from disk, loaded and checked once: the config, the
// calibration it names and the case's meshes. Loading either succeeds completely or
// throws ostd::Error with every problem found, so nothing half-loaded is ever used.
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "daemon/config/case.hpp"
#include "daemon/config/config.hpp"
#include "daemon/model/calibration.hpp"
#include "overlay/renderer.hpp"

namespace ostd::app {

// --config when given, else /etc/ostd/ostd.toml on an installed box, else
// config/ostd.toml of a source tree.
std::filesystem::path default_config_path();

config::Config load_config(const std::filesystem::path& file);
// `dictionary` (tracking.dictionary) bounds the ids of the case's marker layout.
config::Case load_case(const std::filesystem::path& file, std::string_view dictionary = {});
// The case's objects with their meshes loaded, ready for the renderer.
std::vector<overlay::SceneObject> load_scene(const config::Case& c);

// The calibration in `file`; when that file is refused, the newest readable one of its
// store's history (see daemon/calibration/calibration_store.hpp), logged on stderr.
// Throws ostd::Error when neither can be had.
model::Calibration load_calibration_or_last_good(const std::filesystem::path& file);

struct Session {
  config::Config config;
  model::Calibration calibration;
  config::Case case_description;
  std::vector<overlay::SceneObject> scene;
};

Session load_session(const std::filesystem::path& config_file);

}  // namespace ostd::app
