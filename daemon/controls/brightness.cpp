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

}  // namespace

Brightness::Brightness(const config::BrightnessConfig& config, double initial_share,
                       std::ostream& log, const fs::path& backlight_class)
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

double Brightness::overlay_intensity() const {
  return backlight_ ? 1.0 : share_;
}

void Brightness::apply() {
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
    << (backlight_ ? backlight_->string() + " (max " + std::to_string(max_brightness_) + ")"
                   : std::string("the overlay's intensity"));
  if (state_file_) d << ", kept in " << state_file_->string();
  return d.str();
}

}  // namespace ostd::controls
