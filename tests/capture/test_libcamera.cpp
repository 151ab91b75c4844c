// The libcamera: source where no camera is needed: which camera a URI names, the message
// that lists the cameras there are when the one asked for is not (against the real
// libcamera of this machine, whatever cameras it has), the formats it refuses before
// looking, and the exposure and gain controls on libcamera's own control types. Streaming,
// timestamps and loss are tested on vimc in the guest (tests/vm/test_vm_libcamera.cpp).
#include <memory>
#include <sstream>
#include <string>
#include <variant>
#include <vector>

#include <gtest/gtest.h>
#include <libcamera/camera.h>
#include <libcamera/camera_manager.h>
#include <libcamera/control_ids.h>
#include <libcamera/controls.h>

#include "daemon/capture/frame_source.hpp"
#include "daemon/capture/libcamera_controls.hpp"
#include "daemon/capture/libcamera_source.hpp"
#include "daemon/capture/reconnecting_source.hpp"
#include "daemon/common/error.hpp"

namespace ostd::capture {
namespace {

namespace lc = libcamera;

TEST(LibcameraUri, EmptyIsTheFirstCameraDigitsAnIndexAnythingElseAnId) {
  EXPECT_EQ(std::get<size_t>(parse_libcamera_camera("")), 0u);
  EXPECT_EQ(std::get<size_t>(parse_libcamera_camera("0")), 0u);
  EXPECT_EQ(std::get<size_t>(parse_libcamera_camera("12")), 12u);
  EXPECT_EQ(std::get<std::string>(parse_libcamera_camera("platform/vimc.0 Sensor B")),
            "platform/vimc.0 Sensor B");
  EXPECT_EQ(std::get<std::string>(parse_libcamera_camera("/base/soc/i2c0mux/i2c@1/imx708@1a")),
            "/base/soc/i2c0mux/i2c@1/imx708@1a");
  EXPECT_EQ(std::get<std::string>(parse_libcamera_camera("1a")), "1a");
  try {
    parse_libcamera_camera("99999999999999999999");
    FAIL() << "an index of 20 digits was taken";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("camera index 99999999999999999999 is too large"),
              std::string::npos)
        << e.what();
  }
}

std::string choose_error(const LibcameraCamera& wanted, const std::vector<std::string>& ids) {
  try {
    choose_libcamera_camera(wanted, ids);
  } catch (const CameraError& e) {
    EXPECT_EQ(e.fault(), CameraFault::kDeviceGone) << "a camera may still come: it is retried";
    return e.what();
  }
  return "no error";
}

TEST(LibcameraUri, ChoosesByIndexOrIdAndListsTheCamerasThereAreWhenNot) {
  const std::vector<std::string> ids = {"/base/soc/i2c0mux/i2c@1/imx708@1a",
                                        "platform/vimc.0 Sensor B"};
  EXPECT_EQ(choose_libcamera_camera(size_t{1}, ids), 1u);
  EXPECT_EQ(choose_libcamera_camera(std::string("platform/vimc.0 Sensor B"), ids), 1u);
  EXPECT_EQ(choose_libcamera_camera(std::string("/base/soc/i2c0mux/i2c@1/imx708@1a"), ids), 0u);

  const std::string by_index = choose_error(size_t{2}, ids);
  EXPECT_EQ(by_index,
            "libcamera: no camera 2; libcamera lists 2: 0 \"/base/soc/i2c0mux/i2c@1/imx708@1a\", "
            "1 \"platform/vimc.0 Sensor B\"");
  const std::string by_id = choose_error(std::string("imx219"), ids);
  EXPECT_NE(by_id.find("no camera \"imx219\"; libcamera lists 2: 0 \"/base"), std::string::npos)
      << by_id;
  const std::string none = choose_error(size_t{0}, {});
  EXPECT_NE(none.find("libcamera: no camera 0; libcamera lists no camera"), std::string::npos)
      << none;
}

// The cameras this machine's libcamera lists (none on a build machine).
std::vector<std::string> machine_cameras() {
  lc::CameraManager manager;
  EXPECT_EQ(manager.start(), 0);
  std::vector<std::string> ids;
  for (const std::shared_ptr<lc::Camera>& c : manager.cameras()) ids.push_back(c->id());
  manager.stop();
  return ids;
}

TEST(LibcameraSource, ACameraThatIsNotThereIsNamedWithTheOnesThatAre) {
  const std::vector<std::string> ids = machine_cameras();
  config::CameraConfig cam;
  cam.pixel_format = "NV12";
  try {
    LibcameraSource source("/no/such/camera@0", cam);
    FAIL() << "opened " << source.describe();
  } catch (const CameraError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(e.fault(), CameraFault::kDeviceGone);
    EXPECT_NE(msg.find("libcamera: no camera \"/no/such/camera@0\"; libcamera lists "),
              std::string::npos)
        << msg;
    if (ids.empty()) {
      EXPECT_NE(msg.find("lists no camera"), std::string::npos) << msg;
    }
    for (const std::string& id : ids)
      EXPECT_NE(msg.find("\"" + id + "\""), std::string::npos) << msg;
  }
  // The manager was given back: a second attempt (as the reconnecting source makes) can
  // make its own, which libcamera allows only when no other is alive.
  EXPECT_THROW(LibcameraSource("/no/such/camera@0", cam), CameraError);
}

TEST(LibcameraSource, APixelFormatOstdCannotReadIsRefusedBeforeLooking) {
  config::CameraConfig cam;
  cam.pixel_format = "MJPEG";
  try {
    LibcameraSource source("", cam);
    FAIL() << "opened " << source.describe();
  } catch (const CameraError& e) {
    EXPECT_EQ(e.fault(), CameraFault::kWrongFormat);
    EXPECT_EQ(std::string(e.what()),
              "libcamera:0: pixel_format \"MJPEG\" is not one ostd reads through libcamera; "
              "expected YUYV, UYVY, GREY, NV12, YU12, RGB888 or BGR888");
  }
}

TEST(LibcameraSource, TheDaemonKeepsRetryingACameraThatIsNotThereAndSaysWhy) {
  ReconnectOptions options;
  options.attempts = 2;
  options.first_interval_s = 0.01;
  options.max_interval_s = 0.01;
  options.down_frame_s = 0.01;
  std::ostringstream log;
  std::unique_ptr<FrameSource> source =
      open_recovering_source("libcamera:/no/such/camera@0", config::CameraConfig{},
                             config::SimConfig{}, config::TrackingConfig{}, {}, options, log);
  ASSERT_TRUE(source);
  EXPECT_TRUE(source->is_live());
  const std::optional<Frame> f = source->next();
  ASSERT_TRUE(f && f->down);
  EXPECT_EQ(f->down->fault, CameraFault::kDeviceGone);
  EXPECT_NE(f->down->message.find("no camera \"/no/such/camera@0\""), std::string::npos)
      << f->down->message;
  EXPECT_NE(log.str().find("ostd: camera down: device gone: libcamera: no camera"),
            std::string::npos)
      << log.str();
  // Bounded: after the attempts, the daemon exits for systemd to decide.
  EXPECT_THROW(
      {
        for (int i = 0; i < 1000; ++i) source->next();
      },
      CameraError);
}

// A camera's controls as a pipeline handler lists them (libcamera's own types).
lc::ControlInfoMap sensor_controls(bool with_ae = true) {
  lc::ControlInfoMap::Map map;
  map.emplace(&lc::controls::ExposureTime,
              lc::ControlInfo(int32_t{100}, int32_t{33000}, int32_t{10000}));
  map.emplace(&lc::controls::AnalogueGain, lc::ControlInfo(1.0f, 16.0f, 1.0f));
  if (with_ae) map.emplace(&lc::controls::AeEnable, lc::ControlInfo(false, true, true));
  return lc::ControlInfoMap(std::move(map), lc::controls::controls);
}

TEST(LibcameraControls, RangesComeFromTheCameraAndSetValuesGoWithTheNextRequest) {
  const lc::ControlInfoMap info = sensor_controls();
  std::vector<lc::ControlList> queued;
  LibcameraControls controls(info, "libcamera:test",
                             [&](const lc::ControlList& l) { queued.push_back(l); });
  ASSERT_TRUE(controls.exposure_us());
  EXPECT_EQ(controls.exposure_us()->min, 100);
  EXPECT_EQ(controls.exposure_us()->max, 33000);
  EXPECT_EQ(controls.exposure_us()->value, 10000);
  ASSERT_TRUE(controls.gain());
  EXPECT_EQ(controls.gain()->min, 1.0);
  EXPECT_EQ(controls.gain()->max, 16.0);
  EXPECT_EQ(controls.gain()->step, 0.0) << "AnalogueGain is continuous";
  EXPECT_EQ(controls.describe(),
            "exposure 100..33000 us (libcamera ExposureTime), gain 1..16 (libcamera AnalogueGain)");

  controls.set_exposure_us(50000.4);  // beyond the range: the longest there is
  ASSERT_EQ(queued.size(), 1u);
  EXPECT_EQ(queued[0].get(lc::controls::ExposureTime), 33000);
  EXPECT_EQ(queued[0].get(lc::controls::AeEnable), false) << "the camera's own loop goes off";
  EXPECT_EQ(controls.exposure_us()->value, 33000);

  controls.set_gain(0.5);  // below the range
  ASSERT_EQ(queued.size(), 2u);
  EXPECT_FLOAT_EQ(queued[1].get(lc::controls::AnalogueGain).value_or(-1), 1.0f);
  EXPECT_EQ(queued[1].get(lc::controls::AeEnable), false);
  controls.set_gain(2.75);
  EXPECT_FLOAT_EQ(queued[2].get(lc::controls::AnalogueGain).value_or(-1), 2.75f);
  EXPECT_FALSE(queued[2].contains(lc::controls::ExposureTime.id()));
  EXPECT_DOUBLE_EQ(controls.gain()->value, 2.75);
}

TEST(LibcameraControls, MetadataSaysWhatTheSensorUsed) {
  const lc::ControlInfoMap info = sensor_controls();
  LibcameraControls controls(info, "libcamera:test", [](const lc::ControlList&) {});
  lc::ControlList md(lc::controls::controls);
  md.set(lc::controls::ExposureTime, 12000);
  md.set(lc::controls::AnalogueGain, 3.5f);
  controls.update(md);
  // Before ostd sets anything the camera's own choice is where the exposure loop starts.
  EXPECT_EQ(controls.exposure_us()->value, 12000);
  EXPECT_DOUBLE_EQ(controls.gain()->value, 3.5);
  controls.set_exposure_us(20000);
  md.set(lc::controls::ExposureTime, 15000);  // a frame exposed before the new value took
  controls.update(md);
  EXPECT_EQ(controls.exposure_us()->value, 20000) << "what was set stays what the loop sees";
  EXPECT_EQ(controls.reported_exposure_us(), 15000);
  EXPECT_EQ(controls.reported_gain(), 3.5);
}

TEST(LibcameraControls, ACameraWithoutThemSaysSoAndRefusesByName) {
  const lc::ControlInfoMap info(lc::ControlInfoMap::Map{}, lc::controls::controls);
  int queued = 0;
  LibcameraControls controls(info, "libcamera:platform/vimc.0 Sensor B",
                             [&](const lc::ControlList&) { ++queued; });
  EXPECT_FALSE(controls.exposure_us());
  EXPECT_FALSE(controls.gain());
  EXPECT_EQ(controls.describe(),
            "no exposure or gain control (libcamera lists no ExposureTime or AnalogueGain)");
  try {
    controls.set_exposure_us(1000);
    FAIL() << "set an exposure the camera does not have";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()),
              "libcamera:platform/vimc.0 Sensor B: the camera has no ExposureTime control");
  }
  EXPECT_THROW(controls.set_gain(2), Error);
  EXPECT_EQ(queued, 0);
}

TEST(LibcameraControls, WithoutAeEnableOnlyTheValueIsSent) {
  const lc::ControlInfoMap info = sensor_controls(/*with_ae=*/false);
  std::vector<lc::ControlList> queued;
  LibcameraControls controls(info, "libcamera:test",
                             [&](const lc::ControlList& l) { queued.push_back(l); });
  controls.set_exposure_us(5000);
  ASSERT_EQ(queued.size(), 1u);
  EXPECT_FALSE(queued[0].contains(lc::controls::AeEnable.id()));
  EXPECT_EQ(queued[0].get(lc::controls::ExposureTime), 5000);
}

}  // namespace
}  // namespace ostd::capture
