// Without a kernel camera only the failure paths can run here; the vivid tests that
// stream real buffers live with the VM tests. These pin down what a user reads in the
// journal when the configured device is wrong.
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "daemon/capture/frame_source.hpp"
#include "daemon/capture/v4l2_source.hpp"
#include "daemon/common/error.hpp"
#include "tests/capture/temp_dir.hpp"

namespace ostd::capture {
namespace {

std::string open_error(const std::string& uri, const config::CameraConfig& cam = {}) {
  try {
    open_source(uri, cam, config::SimConfig{}, config::TrackingConfig{});
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

TEST(V4l2Source, MissingDeviceIsErrorNamingIt) {
  if (std::filesystem::exists("/dev/video7")) GTEST_SKIP() << "/dev/video7 exists here";
  EXPECT_EQ(open_error("v4l2:/dev/video7"),
            "v4l2:/dev/video7: cannot open: No such file or directory");
}

TEST(V4l2Source, MissingDeviceInAnyFolderIsErrorNamingIt) {
  testing::TempDir dir;
  const std::string dev = (dir / "video0").string();
  EXPECT_EQ(open_error("v4l2:" + dev), "v4l2:" + dev + ": cannot open: No such file or directory");
}

TEST(V4l2Source, NonVideoDeviceFailsQuerycapClearly) {
  EXPECT_EQ(open_error("v4l2:/dev/null"),
            "v4l2:/dev/null: not a V4L2 device (VIDIOC_QUERYCAP: Inappropriate ioctl for device)");
}

TEST(V4l2Source, RegularFileIsNotAV4l2Device) {
  testing::TempDir dir;
  const std::string file = (dir / "frame.raw").string();
  { std::ofstream(file) << "raw"; }
  EXPECT_EQ(open_error("v4l2:" + file).rfind("v4l2:" + file + ": not a V4L2 device", 0), 0u);
}

TEST(V4l2Source, UnknownPixelFormatIsRefusedBeforeOpening) {
  config::CameraConfig cam;
  cam.pixel_format = "RGB3";
  EXPECT_EQ(open_error("v4l2:/dev/null", cam),
            "v4l2:/dev/null: unknown pixel_format \"RGB3\"; expected YUYV, UYVY, GREY, NV12, YU12 "
            "or MJPEG");
}

}  // namespace
}  // namespace ostd::capture
