#pragma once
// A V4L2 camera's exposure and gain through its controls: exposure_time_absolute
// (V4L2_CID_EXPOSURE_ABSOLUTE, in 100 µs) and gain (V4L2_CID_GAIN, else
// V4L2_CID_ANALOGUE_GAIN). Setting one turns the camera's own automatic exposure
// (V4L2_CID_EXPOSURE_AUTO → manual) or gain (V4L2_CID_AUTOGAIN → off) off first, since
// the camera's loop measures the whole frame and ostd's measures the marker.
#include <cstdint>
#include <optional>
#include <string>

#include "daemon/capture/camera_controls.hpp"

namespace ostd::capture {

class V4l2Controls final : public CameraControls {
 public:
  // Borrows `fd` (an open V4L2 device) for its lifetime; `name` is for messages. Finds
  // which controls the device has; it has none of them is not an error.
  V4l2Controls(int fd, std::string name);

  std::optional<ControlRange> exposure_us() const override;
  std::optional<ControlRange> gain() const override;
  void set_exposure_us(double us) override;
  void set_gain(double value) override;
  std::string describe() const override;

 private:
  struct Control {
    uint32_t id = 0;
    std::string name;  // the driver's, e.g. "Gain"
    ControlRange range;
  };
  std::optional<Control> query(uint32_t id) const;
  void set(const Control& control, int32_t value) const;
  void turn_off_auto(uint32_t id, int32_t manual_value, bool& done) const;

  int fd_;
  std::string name_;
  std::optional<Control> exposure_;  // in 100 µs
  std::optional<Control> gain_;
  bool exposure_auto_off_ = false;
  bool gain_auto_off_ = false;
};

}  // namespace ostd::capture
