// The calibrations on real camera images: the stereo checkerboard views that Debian's
// opencv-doc ships (OpenCV's own samples, 640×480, a 9×6 inner-corner board). The left
// camera stands for the tracking camera and the right one for the virtual eye.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <regex>

#include "daemon/calibration/calibration_file.hpp"
#include "tests/e2e/ostd_process.hpp"

namespace ostd::test {
namespace {

namespace fs = std::filesystem;

const fs::path kSamples = "/usr/share/doc/opencv-doc/examples/data";

// Copies leftNN.jpg / rightNN.jpg into two folders as NN.jpg, so pairs match by name.
void copy_views(const std::string& side, const fs::path& to) {
  fs::create_directories(to);
  const std::regex name(side + "([0-9]+)\\.jpg");
  for (const auto& entry : fs::directory_iterator(kSamples)) {
    std::smatch m;
    const std::string file = entry.path().filename().string();
    if (std::regex_match(file, m, name)) fs::copy_file(entry.path(), to / (m[1].str() + ".jpg"));
  }
}

TEST(RealImages, CameraAndEyeCalibrationRunOnOpenCvsStereoSamples) {
  if (!fs::exists(kSamples / "left01.jpg")) {
    GTEST_SKIP() << "opencv-doc is not installed (make deps installs it)";
  }
  const fs::path dir = make_temp_dir("real-images");
  copy_views("left", dir / "left");
  copy_views("right", dir / "right");

  for (const std::string side : {"left", "right"}) {
    const ProcessResult r =
        run_ostd({"calibrate", "camera", "--images", (dir / side).string(), "--board",
                  "checkerboard:9x6:25", "--out", (dir / (side + ".yaml")).string()});
    ASSERT_EQ(r.status, 0) << r.out << r.err;
    const model::Calibration c = calibration::load_calibration(dir / (side + ".yaml"));
    // A 640×480 webcam-class lens: focal length about 535 px, principal point near the
    // centre, clear barrel distortion; a sub-pixel fit on sharp board corners.
    EXPECT_NEAR(c.camera.fx, 535.0, 25.0) << side;
    EXPECT_NEAR(c.camera.fy, c.camera.fx, 5.0) << side;
    EXPECT_NEAR(c.camera.cx, 320.0, 40.0) << side;
    EXPECT_NEAR(c.camera.cy, 240.0, 40.0) << side;
    EXPECT_LT(c.distortion.k1, -0.1) << side;
    std::smatch m;
    ASSERT_TRUE(std::regex_search(r.out, m, std::regex("RMS reprojection error: ([0-9.]+) px")))
        << r.out;
    EXPECT_LT(std::stod(m[1]), 0.5) << side;
    EXPECT_TRUE(fs::exists(dir / (side + ".report.png"))) << side;
  }

  const ProcessResult eye =
      run_ostd({"calibrate", "eye", "--camera-images", (dir / "left").string(), "--eye-images",
                (dir / "right").string(), "--camera-calib", (dir / "left.yaml").string(),
                "--eye-calib", (dir / "right.yaml").string(), "--board", "checkerboard:9x6:25",
                "--display-edge-px", "40", "--out", (dir / "eye.yaml").string()});
  ASSERT_EQ(eye.status, 0) << eye.out << eye.err;
  const model::Calibration c = calibration::load_calibration(dir / "eye.yaml");
  // The two cameras of the rig sit side by side, looking the same way: the rotation
  // between them is small and the baseline is along x.
  const Eigen::Matrix3d R = c.T_eye_cam.topLeftCorner<3, 3>();
  const double angle_deg = std::acos(std::clamp((R.trace() - 1.0) / 2.0, -1.0, 1.0)) * 180 / M_PI;
  EXPECT_LT(angle_deg, 3.0);
  const Eigen::Vector3d t = c.T_eye_cam.topRightCorner<3, 1>();
  EXPECT_GT(std::abs(t.x()), 20.0);
  EXPECT_GT(std::abs(t.x()), 10.0 * std::hypot(t.y(), t.z())) << t.transpose();
  EXPECT_GT(c.scale_factor, 1.0);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace ostd::test
