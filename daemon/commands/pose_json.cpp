#include "daemon/commands/pose_json.hpp"

#include <cmath>
#include <set>

#include <Eigen/LU>

#include "daemon/common/bounded_file.hpp"
#include "daemon/common/error.hpp"

namespace ostd::commands {

namespace {

// A marker tracked by the box is within arm's reach; 100 m is a unit mistake or garbage.
constexpr double kMaxTranslationMm = 1e5;

std::string number_text(double v) {
  char text[64];
  std::snprintf(text, sizeof text, "%g", v);
  return text;
}

}  // namespace

nlohmann::json pose_to_json(const Eigen::Matrix4d& T) {
  nlohmann::json a = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) a.push_back(T(r, c));
  }
  return a;
}

Eigen::Matrix4d parse_pose_json(std::string_view text, const std::string& where) {
  nlohmann::json doc;
  // nlohmann keeps the last of a key written twice without a word; which one was meant
  // cannot be told, so the file is refused instead.
  std::set<std::string> top_keys;
  const nlohmann::json::parser_callback_t refuse_duplicates =
      [&](int depth, nlohmann::json::parse_event_t event, nlohmann::json& parsed) {
        if (event == nlohmann::json::parse_event_t::key && depth == 1 &&
            !top_keys.insert(parsed.get<std::string>()).second) {
          throw Error(where + ": key \"" + parsed.get<std::string>() + "\" written twice");
        }
        return true;
      };
  try {
    doc = nlohmann::json::parse(text.begin(), text.end(), refuse_duplicates);
  } catch (const nlohmann::json::exception& e) {
    throw Error(where + ": not valid JSON: " + e.what());
  }
  const std::string expected = ": expected {\"T_cam_marker\": [16 numbers, row-major, mm]}";
  if (!doc.is_object() || !doc.contains("T_cam_marker")) throw Error(where + expected);
  const nlohmann::json& a = doc["T_cam_marker"];
  if (!a.is_array() || a.size() != 16) throw Error(where + ": T_cam_marker" + expected);
  Eigen::Matrix4d T;
  for (int i = 0; i < 16; ++i) {
    const nlohmann::json& v = a[static_cast<std::size_t>(i)];
    if (!v.is_number() || !std::isfinite(v.get<double>())) {
      throw Error(where + ": T_cam_marker[" + std::to_string(i) + "] is not a finite number");
    }
    T(i / 4, i % 4) = v.get<double>();
  }
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const bool orthonormal = (R.transpose() * R - Eigen::Matrix3d::Identity()).norm() < 1e-6;
  const bool bottom = T.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1), 1e-12);
  if (!orthonormal || R.determinant() < 0 || !bottom) {
    throw Error(where +
                ": T_cam_marker is not a rigid transform (rotation must be orthonormal with "
                "determinant +1, last row 0 0 0 1)");
  }
  const Eigen::Vector3d t = T.topRightCorner<3, 1>();
  if (t.cwiseAbs().maxCoeff() > kMaxTranslationMm) {
    throw Error(where + ": T_cam_marker puts the marker " + number_text(t.norm()) +
                " mm from the camera (at most 1e+05 mm: is it in millimetres?)");
  }
  // Behind the camera nothing can be drawn: the picture would be empty and look like a
  // lost marker, so it is refused instead.
  if (!(t.z() > 0)) {
    throw Error(where + ": T_cam_marker puts the marker at z = " + number_text(t.z()) +
                " mm, not in front of the camera (the camera looks along +z)");
  }
  return T;
}

Eigen::Matrix4d read_pose_file(const std::filesystem::path& file) {
  return parse_pose_json(read_bounded_file(file, "pose file", kMaxPoseBytes), file.string());
}

}  // namespace ostd::commands
