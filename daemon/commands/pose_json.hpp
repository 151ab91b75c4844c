#pragma once
// Poses on the command line's JSON: 16 numbers, row-major, millimetres.
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

namespace ostd::commands {

// A pose file is one object; `ostd track --json` lines (a few hundred bytes) are pose
// files too. Anything larger is the wrong file.
inline constexpr std::uintmax_t kMaxPoseBytes = 64 * 1024;

nlohmann::json pose_to_json(const Eigen::Matrix4d& T);

// Reads {"T_cam_marker": [16 numbers]} (other keys, as `ostd track --json` writes them,
// are allowed; a key written twice is not) from a regular file of at most kMaxPoseBytes,
// and checks that it is a rigid transform whose translation is finite, within 100 m, and
// puts the marker in front of the camera (z > 0). Throws ostd::Error naming the file and
// what was expected.
Eigen::Matrix4d read_pose_file(const std::filesystem::path& file);
// The same for text in memory; `where` starts every message.
Eigen::Matrix4d parse_pose_json(std::string_view text, const std::string& where);

}  // namespace ostd::commands
