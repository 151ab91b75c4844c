// open_source() is the one switch from the config's text to a back-end; a typo there
// must produce a message that says what is accepted.
#include <string>

#include <gtest/gtest.h>

#include "daemon/capture/frame_source.hpp"
#include "daemon/common/error.hpp"

namespace ostd::capture {
namespace {

std::string open_error(const std::string& uri) {
  try {
    open_source(uri, config::CameraConfig{}, config::SimConfig{}, config::TrackingConfig{});
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

void expect_lists_forms(const std::string& msg) {
  for (const char* form :
       {"v4l2:/dev/videoN", "libcamera:[CAMERA]", "images:DIR", "video:FILE", "sim:"}) {
    EXPECT_NE(msg.find(form), std::string::npos) << form << " missing from: " << msg;
  }
}

TEST(OpenSource, UnknownSchemeNamesUriAndListsAcceptedForms) {
  const std::string msg = open_error("rtsp://camera.local/stream");
  EXPECT_EQ(msg.rfind("camera source \"rtsp://camera.local/stream\": unknown scheme \"rtsp\"", 0),
            0u)
      << msg;
  expect_lists_forms(msg);
}

TEST(OpenSource, UriWithoutSchemeIsRefused) {
  const std::string msg = open_error("/dev/video0");
  EXPECT_NE(msg.find("\"/dev/video0\": no scheme"), std::string::npos) << msg;
  expect_lists_forms(msg);
}

TEST(OpenSource, MalformedKnownSchemesAreRefused) {
  EXPECT_NE(open_error("v4l2:").find("needs an absolute device path"), std::string::npos);
  EXPECT_NE(open_error("v4l2:video0").find("needs an absolute device path"), std::string::npos);
  EXPECT_NE(open_error("images:").find("needs a directory"), std::string::npos);
  EXPECT_NE(open_error("video:").find("needs a file"), std::string::npos);
  const std::string msg = open_error("sim:fast");
  EXPECT_NE(msg.find("\"sim:fast\": sim: takes no argument"), std::string::npos) << msg;
  expect_lists_forms(msg);
}

TEST(OpenSource, SimSchemeOpensTheSimulatedCamera) {
  auto src =
      open_source("sim:", config::CameraConfig{}, config::SimConfig{}, config::TrackingConfig{});
  ASSERT_TRUE(src);
  EXPECT_EQ(src->describe().rfind("sim: xy-table 640x480", 0), 0u) << src->describe();
  EXPECT_FALSE(src->is_live());
  EXPECT_EQ(src->dropped(), 0u);
  auto f = src->next();
  ASSERT_TRUE(f);
  EXPECT_TRUE(f->T_cam_marker_truth.has_value());
}

}  // namespace
}  // namespace ostd::capture
