#pragma once
// Poses on the command line's JSON: 16 numbers, row-major, millimetres.
#include <filesystem>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

namespace ostd::app {

nlohmann::json pose_to_json(const Eigen::Matrix4d& T);

// Reads {"T_cam_marker": [16 numbers]} and checks that it is a rigid transform.
// Throws ostd::Error naming the file and what was expected.
Eigen::Matrix4d read_pose_file(const std::filesystem::path& file);

}  // namespace ostd::app
