#include "tests/vm/guest_support.hpp"

#include <cmath>
#include <cstdlib>
#include <fstream>

#include <Eigen/Geometry>

#include "daemon/capture/sim_scene.hpp"
#include "daemon/capture/sim_source.hpp"
#include "daemon/config/config.hpp"
#include "tests/e2e/ostd_process.hpp"

namespace ostd::vm {

std::optional<VividNodes> vivid_or_none(int instance) {
  return find_vivid(instance);
}

cv::Mat marker_picture(const Eigen::Matrix4d& T_cam_marker, double exposure) {
  config::SimConfig sim;
  sim.noise_sigma = 0;
  sim.blur_sigma_px = 0;
  sim.exposure = exposure;
  static thread_local std::optional<capture::SimScene> scene;
  static thread_local double scene_exposure = -1;
  if (!scene || scene_exposure != exposure) {
    scene.emplace(640, 480, sim, config::TrackingConfig{});
    scene_exposure = exposure;
  }
  cv::Mat radiance, gray;
  scene->render(T_cam_marker, radiance);
  radiance.convertTo(gray, CV_8U);
  return gray;
}

Eigen::Matrix4d marker_pose() {
  return capture::sim_marker_pose(config::SimConfig{}, 0);
}

bool wait_until(const std::function<bool()>& done, double timeout_s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (!done()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return true;
}

double rotation_error_deg(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  const Eigen::Matrix3d d = a.topLeftCorner<3, 3>().transpose() * b.topLeftCorner<3, 3>();
  return Eigen::AngleAxisd(d).angle() * 180.0 / M_PI;
}

std::filesystem::path write_v4l2_config(const std::filesystem::path& dir, const std::string& device,
                                        const std::string& camera_extra,
                                        const std::string& tables) {
  const std::filesystem::path cfg = test::source_config_dir();
  std::filesystem::path file = dir / "ostd.toml";
  test::write_file(file, "calibration = \"" + (cfg / "calibration/paper-device.yaml").string() +
                             "\"\ncase = \"" + (cfg / "cases/example/case.toml").string() +
                             "\"\n[camera]\nsource = \"v4l2:" + device +
                             "\"\nwidth = 640\nheight = 480\nfps = 30\n" + camera_extra + "\n" +
                             tables + "\n");
  return file;
}

std::string first_line(const std::filesystem::path& file) {
  std::ifstream in(file);
  std::string s;
  std::getline(in, s);
  return s;
}

bool shell(const std::string& command) {
  return std::system(command.c_str()) == 0;
}

}  // namespace ostd::vm
