// `ostd render` end to end: known points of a case drawn for a known marker pose must
// land within 1 px of where the paper's Eq. 11 puts them on the microdisplay.
#include <gtest/gtest.h>

#include <array>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/model/calibration.hpp"
#include "tests/e2e/ostd_process.hpp"

namespace ostd::test {
namespace {

namespace fs = std::filesystem;

// An axis-aligned cube of side `a` centred on the origin, as ASCII PLY.
std::string cube_ply(double a) {
  const double h = a / 2;
  std::ostringstream s;
  s << "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\n"
       "property float z\nelement face 12\nproperty list uchar int vertex_indices\nend_header\n";
  for (int i = 0; i < 8; ++i)
    s << ((i & 1) ? h : -h) << ' ' << ((i & 2) ? h : -h) << ' ' << ((i & 4) ? h : -h) << '\n';
  const int faces[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                            {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (const auto& f : faces) s << "3 " << f[0] << ' ' << f[1] << ' ' << f[2] << '\n';
  return s.str();
}

struct Fiducial {
  std::array<double, 3> position_mm;
  std::array<int, 3> rgb;
};

TEST(RenderCli, CaseFiducialsLandWhereEq11ProjectsThem) {
  const fs::path dir = make_temp_dir("render-cli");
  // Large enough to cover several display pixels at the paper's scaled depth (≈1886 mm).
  write_file(dir / "cube.ply", cube_ply(16.0));
  const std::vector<Fiducial> fiducials = {{{0, 0, 0}, {255, 0, 0}},
                                           {{60, 0, 0}, {0, 255, 0}},
                                           {{0, 50, 0}, {0, 0, 255}},
                                           {{-50, -40, 20}, {255, 255, 0}}};
  std::ostringstream c;
  c << "name = \"fiducials\"\n";
  for (std::size_t i = 0; i < fiducials.size(); ++i) {
    const Fiducial& f = fiducials[i];
    c << "[[object]]\nname = \"f" << i << "\"\nmesh = \"cube.ply\"\nlit = false\ncolor = ["
      << f.rgb[0] / 255.0 << ", " << f.rgb[1] / 255.0 << ", " << f.rgb[2] / 255.0 << ", 1.0]\n"
      << "position_mm = [" << f.position_mm[0] << ", " << f.position_mm[1] << ", "
      << f.position_mm[2] << "]\n";
  }
  write_file(dir / "case.toml", c.str());
  const fs::path calibration = source_config_dir() / "calibration/paper-device.yaml";
  write_file(dir / "ostd.toml", "calibration = \"" + calibration.string() + "\"\ncase = \"" +
                                    (dir / "case.toml").string() + "\"\n");

  // The marker faces the camera (marker y up = camera -y), tilted a little about y,
  // 400 mm away and 100 mm above the optical axis so that the case is on the display.
  const double a = 0.2;
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() << std::cos(a), 0, std::sin(a), 0, -1, 0, std::sin(a), 0, -std::cos(a);
  T.topRightCorner<3, 1>() << 10, -100, 400;
  std::ostringstream pose;
  pose << "{\"T_cam_marker\": [";
  for (int i = 0; i < 16; ++i) pose << (i ? ", " : "") << T(i / 4, i % 4);
  pose << "]}";
  write_file(dir / "pose.json", pose.str());

  const ProcessResult r =
      run_ostd({"render", "--config", (dir / "ostd.toml").string(), "--pose",
                (dir / "pose.json").string(), "--out", (dir / "out.png").string()});
  ASSERT_EQ(r.status, 0) << r.err;
  const cv::Mat picture = cv::imread((dir / "out.png").string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(picture.empty());

  model::Calibration cal;
  // Table 1, written out here rather than read from the shipped file, so that a wrong
  // value in that file fails this test.
  cal.camera.fx = 520.7812;
  cal.camera.fy = 520.6107;
  cal.camera.cx = 330.9274;
  cal.camera.cy = 237.5057;
  cal.camera.skew = -0.1944;
  cal.T_eye_cam.topRightCorner<3, 1>() << -121.241, 2.0144, -20.8211;
  cal.scale_factor = 4.71428;
  for (const Fiducial& f : fiducials) {
    cv::Mat mask;
    const cv::Scalar bgr(f.rgb[2], f.rgb[1], f.rgb[0]);
    cv::inRange(picture, bgr, bgr, mask);
    const cv::Moments m = cv::moments(mask, true);
    ASSERT_GT(m.m00, 4.0) << "fiducial at " << f.position_mm[0] << "," << f.position_mm[1]
                          << " not drawn";
    const Eigen::Vector2d expected = model::project_to_display(
        cal, T, Eigen::Vector3d(f.position_mm[0], f.position_mm[1], f.position_mm[2]));
    EXPECT_NEAR(m.m10 / m.m00, expected.x(), 1.0);
    EXPECT_NEAR(m.m01 / m.m00, expected.y(), 1.0);
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace ostd::test
