#pragma once
// The seam between the exposure loop (daemon/exposure) and a camera's exposure and gain:
// V4L2 controls or libcamera controls on a real camera, the simulator's exposure on sim:. Both
// controls are taken as linear in the light they let through (twice the value, twice the signal),
// which exposure time is and most sensors' gain codes are near enough for a loop that
// measures the result every frame.
#include <optional>
#include <string>

namespace ostd::capture {

struct ControlRange {
  double min = 0;
  double max = 0;
  double step = 1;   // 0: any value between min and max
  double value = 0;  // as last set or read
};

class CameraControls {
 public:
  virtual ~CameraControls() = default;
  // Exposure time in microseconds; std::nullopt when the camera cannot set it.
  virtual std::optional<ControlRange> exposure_us() const = 0;
  // Gain in the device's own units (its range says which); std::nullopt when it has none.
  virtual std::optional<ControlRange> gain() const = 0;
  // Set the value nearest to the one asked for within the range (the camera's own
  // automatic exposure and gain are turned off first). Throw ostd::Error naming the
  // device when the camera refuses.
  virtual void set_exposure_us(double us) = 0;
  virtual void set_gain(double value) = 0;
  // e.g. "exposure 100..100000 us (V4L2 exposure_time_absolute), gain 0..255 (V4L2 gain)".
  virtual std::string describe() const = 0;
};

}  // namespace ostd::capture
