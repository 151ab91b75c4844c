#include "daemon/app/pose_json.hpp"

#include <fstream>

#include <Eigen/LU>

#include "daemon/common/error.hpp"

namespace ostd::app {

nlohmann::json pose_to_json(const Eigen::Matrix4d& T) {
  nlohmann::json a = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) a.push_back(T(r, c));
  }
  return a;
}

Eigen::Matrix4d read_pose_file(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw Error(file.string() + ": cannot open pose file");
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    throw Error(file.string() + ": not valid JSON: " + e.what());
  }
  const std::string expected = ": expected {\"T_cam_marker\": [16 numbers, row-major, mm]}";
  if (!doc.is_object() || !doc.contains("T_cam_marker")) throw Error(file.string() + expected);
  const nlohmann::json& a = doc["T_cam_marker"];
  if (!a.is_array() || a.size() != 16) throw Error(file.string() + ": T_cam_marker" + expected);
  Eigen::Matrix4d T;
  for (int i = 0; i < 16; ++i) {
    if (!a[static_cast<std::size_t>(i)].is_number()) {
      throw Error(file.string() + ": T_cam_marker[" + std::to_string(i) + "] is not a number");
    }
    T(i / 4, i % 4) = a[static_cast<std::size_t>(i)].get<double>();
  }
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const bool orthonormal = (R.transpose() * R - Eigen::Matrix3d::Identity()).norm() < 1e-6;
  const bool bottom = T.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1), 1e-12);
  if (!orthonormal || R.determinant() < 0 || !bottom) {
    throw Error(file.string() +
                ": T_cam_marker is not a rigid transform (rotation must be orthonormal with "
                "determinant +1, last row 0 0 0 1)");
  }
  return T;
}

}  // namespace ostd::app
