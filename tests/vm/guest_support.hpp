#pragma once
// What the guest's device tests share: skipping cleanly where the kernel's virtual
// devices are not there (a development machine), the marker picture that stands for the
// jaw model in front of vivid, and bounded waiting.
#include <chrono>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <thread>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "tests/vm/vivid.hpp"

namespace ostd::vm {

// The nodes of vivid instance `instance`, or std::nullopt, for GTEST_SKIP: tests in a
// machine without vivid (not the guest) skip instead of failing.
std::optional<VividNodes> vivid_or_none(int instance);

// The example marker (DICT_4X4_50 id 0, 50 mm) rendered by the simulator at T_cam_marker
// through the paper's camera (Table 1, 640×480, which config/calibration/paper-device.yaml
// holds), sharp and without noise, its grey levels times `exposure`, clamped to 0..255.
cv::Mat marker_picture(const Eigen::Matrix4d& T_cam_marker, double exposure = 1.0);
// The sim's XY-table start position (400 mm in front, 100 mm up): a well-seen marker.
Eigen::Matrix4d marker_pose();

// Polls `done` every 20 ms until it is true or `timeout_s` has passed.
bool wait_until(const std::function<bool()>& done, double timeout_s);

// Angle of R_a⁻¹ R_b in degrees.
double rotation_error_deg(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b);

// A config for `ostd` reading `device` (640×480 YUYV) with the shipped calibration and
// example case, `camera_extra` lines in its [camera] table and `tables` after it;
// written to `dir`/ostd.toml, whose path is returned.
std::filesystem::path write_v4l2_config(const std::filesystem::path& dir, const std::string& device,
                                        const std::string& camera_extra = "",
                                        const std::string& tables = "");

// The first line of a (sysfs) file, or "" when it cannot be read.
std::string first_line(const std::filesystem::path& file);

// Runs a shell command in the guest (modprobe, sysfs writes); true when it exits 0.
bool shell(const std::string& command);

}  // namespace ostd::vm
