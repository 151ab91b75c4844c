#include "daemon/capture/libcamera_controls.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <utility>

#include <libcamera/control_ids.h>

#include "daemon/common/error.hpp"

namespace ostd::capture {
namespace {

namespace lc = libcamera;

std::string number(double v) {
  char s[32];
  std::snprintf(s, sizeof s, "%g", v);
  return s;
}

// A scalar control value as a double; std::nullopt for the types these controls never have.
std::optional<double> scalar(const lc::ControlValue& v) {
  if (v.isArray() || v.isNone()) return std::nullopt;
  switch (v.type()) {
    case lc::ControlTypeInteger32:
      return v.get<int32_t>();
    case lc::ControlTypeInteger64:
      return static_cast<double>(v.get<int64_t>());
    case lc::ControlTypeFloat:
      return v.get<float>();
    default:
      return std::nullopt;
  }
}

std::optional<ControlRange> range_of(const lc::ControlInfoMap& info, const lc::ControlId& id,
                                     double step) {
  const auto it = info.find(&id);
  if (it == info.end()) return std::nullopt;
  const std::optional<double> lo = scalar(it->second.min());
  const std::optional<double> hi = scalar(it->second.max());
  if (!lo || !hi || *hi < *lo) return std::nullopt;
  ControlRange r;
  r.min = *lo;
  r.max = *hi;
  r.step = step;
  // The default, where the camera says; else the bottom of the range until metadata tells.
  r.value = scalar(it->second.def()).value_or(*lo);
  return r;
}

}  // namespace

LibcameraControls::LibcameraControls(const lc::ControlInfoMap& info, std::string name,
                                     std::function<void(const lc::ControlList&)> queue)
    : name_(std::move(name)), queue_(std::move(queue)), info_(&info) {
  // ExposureTime is an integer in µs; AnalogueGain a continuous factor.
  exposure_ = range_of(info, lc::controls::ExposureTime, 1.0);
  gain_ = range_of(info, lc::controls::AnalogueGain, 0.0);
  has_ae_enable_ = info.find(&lc::controls::AeEnable) != info.end();
}

std::optional<ControlRange> LibcameraControls::exposure_us() const {
  return exposure_;
}

std::optional<ControlRange> LibcameraControls::gain() const {
  return gain_;
}

void LibcameraControls::queue(const lc::ControlList& list) const {
  queue_(list);
}

void LibcameraControls::set_exposure_us(double us) {
  if (!exposure_) throw Error(name_ + ": the camera has no ExposureTime control");
  const double v = std::round(std::clamp(us, exposure_->min, exposure_->max));
  lc::ControlList list(*info_);
  // Off with every manual value: libcamera keeps no state between requests that a
  // restarted camera would remember, and a pipeline may take AeEnable per request.
  if (has_ae_enable_) list.set(lc::controls::AeEnable, false);
  list.set(lc::controls::ExposureTime, static_cast<int32_t>(v));
  queue(list);
  exposure_->value = v;
  exposure_set_ = true;
}

void LibcameraControls::set_gain(double value) {
  if (!gain_) throw Error(name_ + ": the camera has no AnalogueGain control");
  const double v = std::clamp(value, gain_->min, gain_->max);
  lc::ControlList list(*info_);
  if (has_ae_enable_) list.set(lc::controls::AeEnable, false);
  list.set(lc::controls::AnalogueGain, static_cast<float>(v));
  queue(list);
  gain_->value = v;
  gain_set_ = true;
}

void LibcameraControls::update(const lc::ControlList& metadata) {
  if (const auto e = metadata.get(lc::controls::ExposureTime)) {
    reported_exposure_us_ = *e;
    if (exposure_ && !exposure_set_) exposure_->value = *e;
  }
  if (const auto g = metadata.get(lc::controls::AnalogueGain)) {
    reported_gain_ = *g;
    if (gain_ && !gain_set_) gain_->value = *g;
  }
}

std::string LibcameraControls::describe() const {
  std::string d;
  if (exposure_) {
    d += "exposure " + number(exposure_->min) + ".." + number(exposure_->max) +
         " us (libcamera ExposureTime)";
  }
  if (gain_) {
    d += (d.empty() ? "" : ", ") + std::string("gain ") + number(gain_->min) + ".." +
         number(gain_->max) + " (libcamera AnalogueGain)";
  }
  return d.empty() ? "no exposure or gain control (libcamera lists no ExposureTime or AnalogueGain)"
                   : d;
}

}  // namespace ostd::capture
