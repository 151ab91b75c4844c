#include "daemon/app/session.hpp"

#include <iostream>
#include <sstream>

#include "daemon/calibration/calibration_file.hpp"
#include "daemon/calibration/calibration_store.hpp"
#include "daemon/common/error.hpp"
#include "daemon/config/config_parser.hpp"
#include "overlay/mesh.hpp"

namespace ostd::app {
namespace {

template <class T>
T value_or_throw(config::Parsed<T>&& parsed) {
  if (parsed.problems.empty() && parsed.value) return std::move(*parsed.value);
  std::ostringstream message;
  for (std::size_t i = 0; i < parsed.problems.size(); ++i) {
    if (i > 0) message << '\n';
    message << parsed.problems[i].to_string();
  }
  throw Error(message.str());
}

}  // namespace

std::filesystem::path default_config_path() {
  std::filesystem::path installed = "/etc/ostd/ostd.toml";
  std::error_code ec;
  if (std::filesystem::exists(installed, ec)) return installed;
  return "config/ostd.toml";
}

config::Config load_config(const std::filesystem::path& file) {
  return value_or_throw(config::parse_config_file(file));
}

config::Case load_case(const std::filesystem::path& file, std::string_view dictionary) {
  return value_or_throw(config::parse_case_file(file, dictionary));
}

std::vector<overlay::SceneObject> load_scene(const config::Case& c) {
  std::vector<overlay::SceneObject> scene;
  scene.reserve(c.objects.size());
  for (const config::CaseObject& object : c.objects) {
    overlay::SceneObject s;
    s.name = object.name;
    try {
      s.mesh = overlay::load_mesh(object.mesh);
    } catch (const Error& e) {
      throw Error(c.file.string() + ": object \"" + object.name + "\": " + e.what());
    }
    s.rgba =
        Eigen::Vector4f(static_cast<float>(object.rgba[0]), static_cast<float>(object.rgba[1]),
                        static_cast<float>(object.rgba[2]), static_cast<float>(object.rgba[3]));
    s.lit = object.lit;
    for (int r = 0; r < 4; ++r) {
      for (int col = 0; col < 4; ++col)
        s.T_marker_object(r, col) = object.T_marker_object[r * 4 + col];
    }
    scene.push_back(std::move(s));
  }
  return scene;
}

model::Calibration load_calibration_or_last_good(const std::filesystem::path& file) {
  try {
    return calibration::load_calibration(file);
  } catch (const Error& refused) {
    // The box must keep working: with its current calibration refused (a half-copied
    // push, a typo), the newest good one of the store is used and the journal says so.
    const calibration::StoreListing listing = calibration::CalibrationStore(file).list();
    if (listing.history.empty()) throw;
    const calibration::StoreEntry& last_good = listing.history.front();
    std::cerr << "ostd: calibration refused: " << refused.what() << "; using "
              << last_good.file.string() << " (method " << last_good.record.method << ", date "
              << last_good.record.date << ") from the calibration store" << std::endl;
    return last_good.record.calibration;
  }
}

Session load_session(const std::filesystem::path& config_file) {
  Session session;
  session.config = load_config(config_file);
  session.calibration = load_calibration_or_last_good(session.config.calibration_file);
  session.case_description =
      load_case(session.config.case_file, session.config.tracking.dictionary);
  session.scene = load_scene(session.case_description);
  return session;
}

}  // namespace ostd::app
