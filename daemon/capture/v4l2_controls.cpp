#include "daemon/capture/v4l2_controls.hpp"

#include <linux/videodev2.h>
#include <sys/ioctl.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <utility>

#include "daemon/capture/v4l2_ioctl.hpp"
#include "daemon/common/error.hpp"

namespace ostd::capture {
namespace {

// V4L2_CID_EXPOSURE_ABSOLUTE counts 100 µs.
constexpr double kExposureUnitUs = 100.0;

std::string number(double v) {
  char s[32];
  std::snprintf(s, sizeof s, "%g", v);
  return s;
}

}  // namespace

V4l2Controls::V4l2Controls(int fd, std::string name) : fd_(fd), name_(std::move(name)) {
  exposure_ = query(V4L2_CID_EXPOSURE_ABSOLUTE);
  gain_ = query(V4L2_CID_GAIN);
  if (!gain_) gain_ = query(V4L2_CID_ANALOGUE_GAIN);
}

std::optional<V4l2Controls::Control> V4l2Controls::query(uint32_t id) const {
  v4l2_queryctrl q{};
  q.id = id;
  if (xioctl(fd_, VIDIOC_QUERYCTRL, &q) < 0) return std::nullopt;
  if ((q.flags & V4L2_CTRL_FLAG_DISABLED) || (q.flags & V4L2_CTRL_FLAG_READ_ONLY)) {
    return std::nullopt;
  }
  if (q.type != V4L2_CTRL_TYPE_INTEGER) return std::nullopt;
  Control c;
  c.id = id;
  c.name.assign(reinterpret_cast<const char*>(q.name),
                strnlen(reinterpret_cast<const char*>(q.name), sizeof q.name));
  c.range.min = q.minimum;
  c.range.max = q.maximum;
  c.range.step = q.step > 0 ? q.step : 1;
  c.range.value = q.default_value;
  v4l2_control v{};
  v.id = id;
  if (xioctl(fd_, VIDIOC_G_CTRL, &v) == 0) c.range.value = v.value;
  return c;
}

std::optional<ControlRange> V4l2Controls::exposure_us() const {
  if (!exposure_) return std::nullopt;
  ControlRange r = exposure_->range;
  r.min *= kExposureUnitUs;
  r.max *= kExposureUnitUs;
  r.step *= kExposureUnitUs;
  r.value *= kExposureUnitUs;
  return r;
}

std::optional<ControlRange> V4l2Controls::gain() const {
  if (!gain_) return std::nullopt;
  return gain_->range;
}

void V4l2Controls::turn_off_auto(uint32_t id, int32_t manual_value, bool& done) const {
  if (done) return;
  v4l2_control v{};
  v.id = id;
  v.value = manual_value;
  // A camera without the automatic control has nothing to turn off; one that refuses
  // shows up when the manual value does not stick, which set() reports.
  (void)xioctl(fd_, VIDIOC_S_CTRL, &v);
  done = true;
}

void V4l2Controls::set(const Control& control, int32_t value) const {
  v4l2_control v{};
  v.id = control.id;
  v.value = value;
  if (xioctl(fd_, VIDIOC_S_CTRL, &v) < 0) {
    throw Error(name_ + ": cannot set " + control.name + " to " + std::to_string(value) + ": " +
                std::strerror(errno));
  }
}

void V4l2Controls::set_exposure_us(double us) {
  if (!exposure_) throw Error(name_ + ": the camera has no exposure_time_absolute control");
  turn_off_auto(V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL, exposure_auto_off_);
  const ControlRange& r = exposure_->range;
  double units = std::clamp(us / kExposureUnitUs, r.min, r.max);
  units = r.min + std::round((units - r.min) / r.step) * r.step;
  const auto value = static_cast<int32_t>(std::clamp(units, r.min, r.max));
  set(*exposure_, value);
  exposure_->range.value = value;
}

void V4l2Controls::set_gain(double gain) {
  if (!gain_) throw Error(name_ + ": the camera has no gain control");
  turn_off_auto(V4L2_CID_AUTOGAIN, 0, gain_auto_off_);
  const ControlRange& r = gain_->range;
  double g = std::clamp(gain, r.min, r.max);
  g = r.min + std::round((g - r.min) / r.step) * r.step;
  const auto value = static_cast<int32_t>(std::clamp(g, r.min, r.max));
  set(*gain_, value);
  gain_->range.value = value;
}

std::string V4l2Controls::describe() const {
  std::string d;
  if (exposure_) {
    d += "exposure " + number(exposure_->range.min * kExposureUnitUs) + ".." +
         number(exposure_->range.max * kExposureUnitUs) + " us (" + exposure_->name + ")";
  }
  if (gain_) {
    d += (d.empty() ? "" : ", ") + std::string("gain ") + number(gain_->range.min) + ".." +
         number(gain_->range.max) + " (" + gain_->name + ")";
  }
  return d.empty() ? "no exposure or gain control" : d;
}

}  // namespace ostd::capture
