#include "daemon/controls/brightness.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <system_error>
#include <vector>

#include "daemon/common/error.hpp"

namespace ostd::controls {
namespace {

namespace fs = std::filesystem;

std::optional<long> read_number(const fs::path& file) {
  std::ifstream in(file);
  long v = 0;
  if (in >> v) return v;
  return std::nullopt;
}

// A sysfs attribute written in one write(2), as the kernel takes it; "" when it took it,
// else why not (the driver's errno: EINVAL for a period the controller cannot make).
std::string write_attribute(const fs::path& file, const std::string& value) {
  // O_TRUNC as a shell's ">" does: sysfs ignores it, a plain file (a test's) needs it.
  const int fd = ::open(file.c_str(), O_WRONLY | O_TRUNC | O_CLOEXEC);
  if (fd < 0) return std::strerror(errno);
  const bool ok = ::write(fd, value.data(), value.size()) == static_cast<ssize_t>(value.size());
  const int e = errno;
  ::close(fd);
  return ok ? std::string() : std::strerror(e);
}

// What a PWM controller is called in the config: its device's name, which stays (the
// pwmchipN number does not).
std::string pwm_device_name(const fs::path& chip) {
  std::error_code ec;
  const fs::path device = fs::read_symlink(chip / "device", ec);
  return ec ? std::string() : device.filename().string();
}

}  // namespace

Brightness::Brightness(const config::BrightnessConfig& config, double initial_share,
                       std::ostream& log, const fs::path& backlight_class,
                       const fs::path& pwm_class)
    : steps_(config.steps), log_(log) {
  level_ = std::clamp(static_cast<int>(std::lround(initial_share * steps_)), 1, steps_);
  share_ = std::clamp(initial_share, 0.0, 1.0);

  // The backlight: none, the only one there is, or the one named.
  std::error_code ec;
  if (config.backlight == "auto") {
    std::vector<fs::path> found;
    for (const auto& entry : fs::directory_iterator(backlight_class, ec)) {
      found.push_back(entry.path());
    }
    if (found.size() == 1) backlight_ = found.front();
    if (found.size() > 1) {
      log_ << "ostd: brightness: " << found.size() << " backlight devices in "
           << backlight_class.string()
           << "; name one in brightness.backlight (using the overlay's intensity)" << std::endl;
    }
  } else if (config.backlight != "none") {
    const fs::path device = backlight_class / config.backlight;
    if (!fs::exists(device / "brightness", ec)) {
      throw Error("brightness.backlight: no backlight device \"" + config.backlight + "\" in " +
                  backlight_class.string());
    }
    backlight_ = device;
  }
  if (backlight_) {
    const std::optional<long> max = read_number(*backlight_ / "max_brightness");
    if (!max || *max <= 0) {
      log_ << "ostd: brightness: " << backlight_->string()
           << "/max_brightness is unreadable; using the overlay's intensity" << std::endl;
      backlight_.reset();
    } else {
      max_brightness_ = *max;
    }
  }

  if (!config.pwm.empty()) open_pwm(config, pwm_class);

  // The kept level, written as "level/steps" so that a change of steps keeps the share.
  fs::path dir = config.state_dir;
  if (dir.empty()) {
    if (const char* state = std::getenv("STATE_DIRECTORY"); state != nullptr && *state != 0) {
      // systemd may give several folders, separated by colons; the first is ours.
      dir = std::string(state).substr(0, std::string(state).find(':'));
    }
  }
  if (!dir.empty()) {
    state_file_ = dir / "brightness";
    std::ifstream in(*state_file_);
    if (in) {
      int level = 0, steps = 0;
      char slash = 0;
      if (in >> level >> slash >> steps && slash == '/' && steps > 0 && level >= 0 &&
          level <= steps) {
        // Off stays off; any lit level stays lit whatever the new number of steps.
        level_ = level == 0 ? 0
                            : std::clamp(static_cast<int>(std::lround(static_cast<double>(level) *
                                                                      steps_ / steps)),
                                         1, steps_);
        share_ = static_cast<double>(level_) / steps_;
      } else {
        log_ << "ostd: brightness: " << state_file_->string()
             << " is not \"LEVEL/STEPS\"; starting at level " << level_ << std::endl;
      }
    }
  }
  apply();
}

void Brightness::step(int delta) {
  if (level_ == 0 && delta < 0) return;  // already off; down must not light it
  set_level(std::clamp(level_ + delta, 1, steps_));
}

void Brightness::set_level(int level) {
  level = std::clamp(level, 0, steps_);
  const double share = static_cast<double>(level) / steps_;
  if (level == level_ && share == share_) return;
  level_ = level;
  share_ = share;
  apply();
  save();
}

// The controller by its device's name (or pwmchipN), the channel exported if it is not
// yet, its period set, and enabled at a duty cycle of 0; apply() then sets the duty cycle.
void Brightness::open_pwm(const config::BrightnessConfig& config, const fs::path& pwm_class) {
  const std::size_t colon = config.pwm.rfind(':');
  const std::string name = config.pwm.substr(0, colon);
  const std::string channel = config.pwm.substr(colon + 1);
  std::error_code ec;
  std::vector<std::string> seen;
  fs::path chip;
  for (const auto& entry : fs::directory_iterator(pwm_class, ec)) {
    const std::string device = pwm_device_name(entry.path());
    const std::optional<long> count = read_number(entry.path() / "npwm");
    seen.push_back(entry.path().filename().string() + " (" + (device.empty() ? "?" : device) +
                   ", " + (count ? std::to_string(*count) : "?") + " channels)");
    if (entry.path().filename() == name || device == name) chip = entry.path();
  }
  const std::string where = "brightness.pwm = \"" + config.pwm + "\": ";
  if (chip.empty()) {
    std::string list;
    for (const std::string& s : seen) list += (list.empty() ? "" : ", ") + s;
    throw Error(where + "no PWM controller \"" + name + "\" in " + pwm_class.string() + " (" +
                (list.empty() ? "none there" : list) + ")");
  }
  const std::optional<long> count = read_number(chip / "npwm");
  if (!count || std::stol(channel) >= *count) {
    throw Error(where + chip.string() + " has " + (count ? std::to_string(*count) : "no") +
                " channels (0.." + (count ? std::to_string(*count - 1) : "?") + ")");
  }
  const fs::path dir = chip / ("pwm" + channel);
  if (!fs::exists(dir, ec)) {
    if (std::string e = write_attribute(chip / "export", channel); !e.empty()) {
      throw Error(where + "cannot export channel " + channel + " of " + chip.string() + ": " + e);
    }
  }
  if (!fs::exists(dir / "duty_cycle", ec)) {
    throw Error(where + "channel " + channel + " of " + chip.string() +
                " is not there after its export");
  }
  // The period first: a duty cycle in force longer than the new period makes the kernel
  // refuse it, and then it goes in after a duty cycle of 0. Dark until apply().
  const std::string period = std::to_string(config.pwm_period_ns);
  std::string e = write_attribute(dir / "period", period);
  if (!e.empty() && write_attribute(dir / "duty_cycle", "0").empty()) {
    e = write_attribute(dir / "period", period);
  }
  if (!e.empty()) {
    throw Error(where + "cannot set " + (dir / "period").string() + " to " + period + ": " + e +
                " (a period the controller cannot make? set brightness.pwm_period_ns)");
  }
  for (const char* attribute : {"duty_cycle", "enable"}) {
    const std::string value = attribute == std::string("enable") ? "1" : "0";
    if (e = write_attribute(dir / attribute, value); !e.empty()) {
      std::string message = where;
      message.append("cannot set ").append((dir / attribute).string());
      message.append(" to ").append(value).append(": ").append(e);
      throw Error(message);
    }
  }
  pwm_ = dir;
  pwm_period_ns_ = config.pwm_period_ns;
}

double Brightness::overlay_intensity() const {
  return backlight_ || pwm_ ? 1.0 : share_;
}

void Brightness::apply() {
  if (pwm_) {
    const long duty = std::lround(static_cast<double>(pwm_period_ns_) * share_);
    if (std::string e = write_attribute(*pwm_ / "duty_cycle", std::to_string(duty)); !e.empty()) {
      log_ << "ostd: brightness: cannot write " << (*pwm_ / "duty_cycle").string() << ": " << e
           << "; using the overlay's intensity" << std::endl;
      pwm_.reset();
    }
    return;
  }
  if (!backlight_) return;
  const long value = std::lround(static_cast<double>(max_brightness_) * share_);
  std::ofstream out(*backlight_ / "brightness");
  out << value << '\n';
  out.flush();
  if (!out) {
    log_ << "ostd: brightness: cannot write " << (*backlight_ / "brightness").string() << ": "
         << std::strerror(errno) << "; using the overlay's intensity" << std::endl;
    backlight_.reset();
  }
}

void Brightness::save() const {
  if (!state_file_) return;
  const fs::path tmp = state_file_->parent_path() / ".brightness.tmp";
  const std::string text = std::to_string(level_) + "/" + std::to_string(steps_) + "\n";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  bool ok = fd >= 0 && ::write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size()) &&
            ::fsync(fd) == 0;
  const int e = errno;
  if (fd >= 0) ::close(fd);
  std::error_code ec;
  if (ok) fs::rename(tmp, *state_file_, ec);
  if (!ok || ec) {
    log_ << "ostd: brightness: cannot keep the level in " << state_file_->string() << ": "
         << (ec ? ec.message() : std::strerror(e)) << std::endl;
    return;
  }
  // The rename is only durable once the folder is flushed too.
  const int dir = ::open(state_file_->parent_path().c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir >= 0) {
    ::fsync(dir);
    ::close(dir);
  }
}

std::string Brightness::describe() const {
  std::ostringstream d;
  d << "brightness " << level_ << "/" << steps_ << " on "
    << (pwm_         ? pwm_->string() + " (period " + std::to_string(pwm_period_ns_) + " ns)"
        : backlight_ ? backlight_->string() + " (max " + std::to_string(max_brightness_) + ")"
                     : std::string("the overlay's intensity"));
  if (state_file_) d << ", kept in " << state_file_->string();
  return d.str();
}

}  // namespace ostd::controls
