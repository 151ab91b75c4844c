#pragma once
// A libcamera camera's exposure and gain through its controls: ExposureTime (µs) and
// AnalogueGain (a factor, 1.0 = none), with AeEnable turned off whenever either is set,
// since the camera's algorithm measures the whole frame and ostd's measures the marker.
// libcamera applies controls per request: a value set here goes with the next request
// the source hands back to the camera, and a completed request's metadata says what the
// sensor really used.
#include <functional>
#include <optional>
#include <string>

#include <libcamera/controls.h>

#include "daemon/capture/camera_controls.hpp"

namespace ostd::capture {

class LibcameraControls final : public CameraControls {
 public:
  // `info` is the camera's Camera::controls() (what it accepts and in which range),
  // `name` names it in messages, `queue` takes the controls to send with the next request.
  LibcameraControls(const libcamera::ControlInfoMap& info, std::string name,
                    std::function<void(const libcamera::ControlList&)> queue);

  std::optional<ControlRange> exposure_us() const override;
  std::optional<ControlRange> gain() const override;
  void set_exposure_us(double us) override;
  void set_gain(double value) override;
  std::string describe() const override;

  // A completed request's metadata: the ExposureTime and AnalogueGain the sensor used.
  // Until a value is set here, the ranges' value follows them (the camera's own choice).
  void update(const libcamera::ControlList& metadata);
  std::optional<double> reported_exposure_us() const { return reported_exposure_us_; }
  std::optional<double> reported_gain() const { return reported_gain_; }

 private:
  void queue(const libcamera::ControlList& list) const;

  std::string name_;
  std::function<void(const libcamera::ControlList&)> queue_;
  const libcamera::ControlInfoMap* info_;  // the camera's, which outlives this
  std::optional<ControlRange> exposure_;
  std::optional<ControlRange> gain_;
  bool has_ae_enable_ = false;
  bool exposure_set_ = false;
  bool gain_set_ = false;
  std::optional<double> reported_exposure_us_;
  std::optional<double> reported_gain_;
};

}  // namespace ostd::capture
