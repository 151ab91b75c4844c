#include "daemon/recalibration/guided_spaam.hpp"

#include <cmath>
#include <cstdio>
#include <system_error>
#include <utility>

#include <Eigen/Geometry>

#include "daemon/calibration/calibration_store.hpp"
#include "daemon/calibration/spaam_points.hpp"
#include "daemon/common/error.hpp"

namespace ostd::recalibration {
namespace {

std::string fixed(double v, int decimals) {
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", decimals, v);
  return text;
}

std::string pixel_text(const Eigen::Vector2i& px) {
  return "(" + std::to_string(px.x()) + ", " + std::to_string(px.y()) + ")";
}

// The display fits about 40 letters a line at its message size: a long reason (the
// solver's say what to do) is broken at spaces into lines of at most this many, and cut
// after kMaxReasonLines; the journal has it whole.
constexpr std::size_t kLineLetters = 38;
constexpr std::size_t kMaxReasonLines = 4;

std::string wrapped(const std::string& text) {
  std::vector<std::string> lines;
  std::string line;
  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t end = text.find(' ', start);
    if (end == std::string::npos) end = text.size();
    const std::string word = text.substr(start, end - start);
    start = end + 1;
    if (word.empty()) continue;
    if (!line.empty() && line.size() + 1 + word.size() > kLineLetters) {
      lines.push_back(line);
      line.clear();
    }
    if (!line.empty()) line += ' ';
    line += word;
  }
  if (!line.empty()) lines.push_back(line);
  if (lines.size() > kMaxReasonLines) {
    lines.resize(kMaxReasonLines);
    lines.back() += " ...";
  }
  std::string out;
  for (const std::string& l : lines) {
    if (!out.empty()) out += '\n';
    out += l;
  }
  return out;
}

const char* kind_name(controls::PressKind kind) {
  return kind == controls::PressKind::kLong ? "long press" : "short press";
}

}  // namespace

StoreSink::StoreSink(std::filesystem::path calibration_file) : file_(std::move(calibration_file)) {}

std::string StoreSink::commit(const model::Calibration& calibration, double rms_px) {
  return calibration::commit_calibration(file_, calibration, kMethod, rms_px).id;
}

std::string StoreSink::keep_alignments(std::span<const model::SpaamCorrespondence> alignments) {
  // Written beside and renamed into place, so that a reader never sees half of it.
  const std::filesystem::path file = file_.parent_path() / "spaam-alignments.csv";
  const std::filesystem::path tmp = file_.parent_path() / ".spaam-alignments.csv.tmp";
  try {
    calibration::write_spaam_points(tmp, alignments);
    std::error_code ec;
    std::filesystem::rename(tmp, file, ec);
    if (ec) throw Error(file.string() + ": " + ec.message());
  } catch (const Error&) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    return {};
  }
  return file.string();
}

std::vector<Eigen::Vector2i> target_pixels(const config::RecalibrationConfig& config, int width,
                                           int height) {
  std::vector<Eigen::Vector2i> targets;
  if (!config.targets_px.empty()) {
    for (const auto& [u, v] : config.targets_px) targets.emplace_back(u, v);
    return targets;
  }
  const auto at = [](double share, int size) {
    return static_cast<int>(std::lround(share * static_cast<double>(size)));
  };
  for (const double row : {0.25, 0.75}) {
    for (int k = 0; k < 4; ++k) {
      // Back along the bottom row: the path snakes, and alternate targets form a
      // checkerboard on the grid.
      const int column = row < 0.5 ? k : 3 - k;
      targets.emplace_back(at((2 * column + 1) / 8.0, width), at(row, height));
    }
  }
  return targets;
}

std::string targets_problem(const config::RecalibrationConfig& config, int width, int height) {
  const std::vector<Eigen::Vector2i> targets = target_pixels(config, width, height);
  for (std::size_t i = 0; i < targets.size(); ++i) {
    const Eigen::Vector2i& px = targets[i];
    if (px.x() < 0 || px.y() < 0 || px.x() >= width || px.y() >= height) {
      return "recalibration.targets_px[" + std::to_string(i) + "] = [" + std::to_string(px.x()) +
             ", " + std::to_string(px.y()) + "] is outside the " + std::to_string(width) + "x" +
             std::to_string(height) + " display of the calibration (u 0 to " +
             std::to_string(width - 1) + ", v 0 to " + std::to_string(height - 1) + ")";
    }
  }
  return {};
}

GuidedSpaam::GuidedSpaam(const config::RecalibrationConfig& config, int display_width,
                         int display_height, CalibrationSink& sink, std::ostream& log)
    : targets_(target_pixels(config, display_width, display_height)),
      max_rms_px_(config.max_rms_px),
      point_mm_(config.point_mm[0], config.point_mm[1], config.point_mm[2]),
      point_name_(point_mm_.isZero() ? "the marker's centre" : "the marked point"),
      sink_(sink),
      log_(log) {
  if (const std::string problem = targets_problem(config, display_width, display_height);
      !problem.empty()) {
    throw Error(problem);
  }
}

bool GuidedSpaam::running_or_starting_locked() const {
  bool running = phase_ == Phase::kAligning;
  // What the queued requests will leave, in order.
  for (const Request& r : requests_) {
    if (r.action == Action::kStart && !running) running = true;
    if (r.action == Action::kCancel) running = false;
    if (r.action == Action::kLongPress) running = !running;
  }
  return running;
}

Reply GuidedSpaam::request_start(const std::string& by) {
  std::lock_guard lock(mutex_);
  if (running_or_starting_locked()) {
    return {false,
            "a recalibration is already running: confirm each target with a short press or "
            "`ostdctl recalibrate confirm`, or end it with a long press or `ostdctl recalibrate "
            "cancel`"};
  }
  requests_.push_back({Action::kStart, by});
  return {true, "recalibration started: align the crosshair on the display with " + point_name_ +
                    " and confirm each of the " + std::to_string(targets_.size()) +
                    " targets with a short press (or `ostdctl recalibrate confirm`)"};
}

Reply GuidedSpaam::request_confirm(const std::string& by) {
  std::lock_guard lock(mutex_);
  if (!running_or_starting_locked()) {
    return {false,
            "no recalibration is running: start one with a long press or `ostdctl "
            "recalibrate`"};
  }
  requests_.push_back({Action::kConfirm, by});
  return {true, "confirmation asked for; `ostdctl status` shows whether it was taken"};
}

Reply GuidedSpaam::request_cancel(const std::string& by) {
  std::lock_guard lock(mutex_);
  if (!running_or_starting_locked()) return {false, "no recalibration is running"};
  requests_.push_back({Action::kCancel, by});
  return {true, "recalibration cancelled; the calibration in force stays"};
}

void GuidedSpaam::button(controls::PressKind kind) {
  std::lock_guard lock(mutex_);
  requests_.push_back(
      {kind == controls::PressKind::kLong ? Action::kLongPress : Action::kShortPress,
       std::string("the button (") + kind_name(kind) + ")"});
}

void GuidedSpaam::observe(const Observation& observation, const model::Calibration& in_use) {
  std::vector<std::string> lines;
  {
    std::lock_guard lock(mutex_);
    now_us_ = observation.t_capture_us;
    while (!requests_.empty()) {
      const Request r = std::move(requests_.front());
      requests_.pop_front();
      switch (r.action) {
        case Action::kStart:
          if (phase_ == Phase::kIdle) start_locked(r, in_use, now_us_);
          break;
        case Action::kLongPress:
          if (phase_ == Phase::kIdle) {
            start_locked(r, in_use, now_us_);
          } else {
            end_locked("RECALIBRATION CANCELLED\nthe calibration in force stays",
                       "cancelled by " + r.by + " at target " + std::to_string(target_ + 1) +
                           " of " + std::to_string(targets_.size()),
                       now_us_);
          }
          break;
        case Action::kCancel:
          if (phase_ == Phase::kAligning) {
            end_locked("RECALIBRATION CANCELLED\nthe calibration in force stays",
                       "cancelled by " + r.by + " at target " + std::to_string(target_ + 1) +
                           " of " + std::to_string(targets_.size()),
                       now_us_);
          }
          break;
        case Action::kConfirm:
        case Action::kShortPress:
          if (phase_ == Phase::kAligning) confirm_locked(r, observation, now_us_);
          break;
      }
    }
    lines.swap(log_lines_);
  }
  for (const std::string& line : lines) log_ << "ostd: recalibration " << line << std::endl;
}

void GuidedSpaam::start_locked(const Request& r, const model::Calibration& in_use, int64_t t_us) {
  phase_ = Phase::kAligning;
  base_ = in_use;
  alignments_.clear();
  target_ = 0;
  refused_ = 0;
  note_.clear();
  result_text_.clear();
  result_until_us_ = t_us;
  log_lines_.push_back(
      "started by " + r.by + ": " + std::to_string(targets_.size()) +
      " targets; align the crosshair with " + point_name_ + " (case frame " +
      fixed(point_mm_.x(), 1) + ", " + fixed(point_mm_.y(), 1) + ", " + fixed(point_mm_.z(), 1) +
      " mm) and confirm each with a short press; a long press cancels. Target 1 at " +
      pixel_text(targets_[0]));
}

void GuidedSpaam::confirm_locked(const Request& r, const Observation& observation, int64_t t_us) {
  const std::string which =
      "target " + std::to_string(target_ + 1) + " of " + std::to_string(targets_.size());
  if (!observation.T_cam_marker) {
    ++refused_;
    const std::string problem(observation.problem);
    note_ = "NOT TAKEN: " + problem;
    log_lines_.push_back("confirmation of " + which + " by " + r.by + " refused: " + problem +
                         "; align again and confirm");
    return;
  }
  note_.clear();
  const Eigen::Vector3d p_cam = (*observation.T_cam_marker * point_mm_.homogeneous()).head<3>();
  const Eigen::Vector2i& px = targets_[target_];
  alignments_.push_back({p_cam, px.cast<double>()});
  log_lines_.push_back(which + " at " + pixel_text(px) + " confirmed by " + r.by + ": point (" +
                       fixed(p_cam.x(), 1) + ", " + fixed(p_cam.y(), 1) + ", " +
                       fixed(p_cam.z(), 1) + ") mm in the camera");
  ++target_;
  if (target_ == targets_.size()) {
    finish_locked(t_us);
  } else {
    log_lines_.push_back("target " + std::to_string(target_ + 1) + " of " +
                         std::to_string(targets_.size()) + " at " + pixel_text(targets_[target_]));
  }
}

void GuidedSpaam::finish_locked(int64_t t_us) {
  const std::string kept = sink_.keep_alignments(alignments_);
  const std::string where = kept.empty() ? "" : " (the alignments are in " + kept + ")";
  model::SpaamResult r;
  try {
    r = model::solve_spaam(alignments_);
  } catch (const Error& e) {
    end_locked("RECALIBRATION DISCARDED\n" + wrapped(e.what()) + "\nthe old calibration stays",
               std::string("discarded: ") + e.what() + "; keeping the calibration in force" + where,
               t_us);
    return;
  }
  const std::string residual = "RMS " + fixed(r.rms_px, 2) + " px (max " + fixed(r.max_px, 2) +
                               " px, " + fixed(r.rms_mm, 2) + " mm at " +
                               fixed(r.working_distance_mm, 0) + " mm)";
  if (r.rms_px > max_rms_px_) {
    end_locked("RECALIBRATION DISCARDED\nRMS " + fixed(r.rms_px, 1) + " px, above the limit " +
                   fixed(max_rms_px_, 1) + " px\nthe old calibration stays",
               "discarded: " + residual + " is above recalibration.max_rms_px " +
                   fixed(max_rms_px_, 2) + " px; keeping the calibration in force" + where,
               t_us);
    return;
  }
  model::Calibration c = base_;
  c.P_display_cam = r.P_display_cam;
  std::string id;
  try {
    id = sink_.commit(c, r.rms_px);
  } catch (const Error& e) {
    end_locked("RECALIBRATION DISCARDED\n" + wrapped(e.what()) + "\nthe old calibration stays",
               std::string("discarded: the calibration store refused it: ") + e.what() +
                   "; keeping the calibration in force" + where,
               t_us);
    return;
  }
  end_locked("RECALIBRATED\nRMS " + fixed(r.rms_px, 1) + " px over " +
                 std::to_string(alignments_.size()) + " alignments",
             "accepted: " + residual + ", stored as " + id + where, t_us);
}

void GuidedSpaam::end_locked(const std::string& shown, const std::string& last, int64_t t_us) {
  phase_ = Phase::kIdle;
  note_.clear();
  result_text_ = shown;
  result_until_us_ = t_us + kResultShownUs;
  last_ = last;
  log_lines_.push_back(last);
}

std::string GuidedSpaam::aligning_text_locked() const {
  // Alternate targets from nearer and farther: points at one depth are in one plane,
  // which the solver refuses.
  std::string text = "RECALIBRATION  " + std::to_string(target_ + 1) + " of " +
                     std::to_string(targets_.size()) + "\nput + on " + point_name_ + ", press\n" +
                     (target_ % 2 == 0 ? "from closer" : "from farther away");
  if (!note_.empty()) text += "\n" + note_;
  return text + "\nlong press: cancel";
}

Guidance GuidedSpaam::guidance() const {
  std::lock_guard lock(mutex_);
  Guidance g;
  if (phase_ == Phase::kAligning) {
    const Eigen::Vector2i& px = targets_[target_];
    g.crosshair_px = px;
    g.message = aligning_text_locked();
    g.hide_case = true;
    // The text in the half of the display the crosshair is not in. base_ is the
    // calibration in force, whose display this is.
    g.message_at_bottom = 2 * px.y() < base_.display_height;
  } else if (!result_text_.empty() && now_us_ < result_until_us_) {
    g.message = result_text_;
  }
  return g;
}

Progress GuidedSpaam::progress() const {
  std::lock_guard lock(mutex_);
  Progress p;
  p.phase = phase_;
  p.targets = static_cast<int>(targets_.size());
  if (phase_ == Phase::kAligning) {
    p.target = static_cast<int>(target_) + 1;
    p.target_px = targets_[target_];
  }
  p.refused = refused_;
  p.last = last_;
  return p;
}

std::vector<model::SpaamCorrespondence> GuidedSpaam::alignments() const {
  std::lock_guard lock(mutex_);
  return alignments_;
}

}  // namespace ostd::recalibration
