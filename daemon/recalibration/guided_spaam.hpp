#pragma once
// The guided SPAAM recalibration on the box, for the wearer's eye: a crosshair at each
// target pixel in turn; the wearer moves the head until the crosshair sits on the marked
// point of the jaw model and confirms with a short press of buttons.recalibrate; each
// confirmation pairs that target with the marked point in tracking-camera coordinates at
// that frame (the alignments `ostd calibrate spaam` reads, spaam_points.hpp). After the
// last target the projection is solved as `calibrate spaam` solves it, and kept only when
// its RMS residual is within recalibration.max_rms_px; otherwise it is discarded with the
// reason, and the calibration in force stays. A long press starts and cancels.
//
// The frame loop sees only FrameGuide: it feeds every frame's observation and draws the
// guidance. Requests (the buttons, the control socket) are queued and carried out at the
// next observation, on the loop's thread, so that a confirmation is resolved with the
// frame captured when it was made, and the loop's calibration is the base of a new run.
#include <cstdint>
#include <deque>
#include <filesystem>
#include <mutex>
#include <optional>
#include <ostream>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "daemon/config/config.hpp"
#include "daemon/controls/press_detector.hpp"
#include "daemon/model/calibration.hpp"
#include "daemon/model/spaam_solver.hpp"

namespace ostd::recalibration {

// What one camera frame says about the marked point.
struct Observation {
  int64_t t_capture_us = 0;
  // Case frame → camera (mm) of a pose fit to align with: verified, and not ambiguous.
  // Empty when there is none, and then `problem` says why ("the marker is not in view");
  // a view of text that outlives the call (the frame loop's are literals), so that a
  // frame costs no allocation.
  std::optional<Eigen::Matrix4d> T_cam_marker;
  std::string_view problem;
};

// What the display shows for the recalibration.
struct Guidance {
  std::optional<Eigen::Vector2i> crosshair_px;  // the target being aligned, while one is
  std::string message;                          // lines separated by '\n'; "" = none
  bool message_at_bottom = false;               // kept away from the crosshair
  // While aligning the case is not drawn: drawn with the calibration being replaced, it
  // would sit beside the jaw and pull the wearer's eye away from the crosshair.
  bool hide_case = false;
};

// The seam the frame loop uses.
class FrameGuide {
 public:
  virtual ~FrameGuide() = default;
  // Once per frame, after tracking, with the calibration the loop draws with.
  virtual void observe(const Observation& observation, const model::Calibration& in_use) = 0;
  virtual Guidance guidance() const = 0;
};

// Where an accepted calibration and every finished run's alignments go.
class CalibrationSink {
 public:
  virtual ~CalibrationSink() = default;
  // Makes `calibration` the one in force; returns what messages call it (the store's
  // id). Throws ostd::Error when it cannot, and then nothing changed.
  virtual std::string commit(const model::Calibration& calibration, double rms_px) = 0;
  // Keeps the alignments of a run, accepted or discarded, for `ostd calibrate spaam`.
  // Returns where, or "" when they were not kept; never throws.
  virtual std::string keep_alignments(std::span<const model::SpaamCorrespondence> alignments) = 0;
};

// The calibration store of the configured calibration file (calibration_store.hpp): the
// calibration it replaces goes to history, every file is written atomically, and the
// daemon's CalibrationReloader sees the file change and draws with it from the next
// frame. The alignments go to `spaam-alignments.csv` in the store's folder.
class StoreSink final : public CalibrationSink {
 public:
  explicit StoreSink(std::filesystem::path calibration_file);
  std::string commit(const model::Calibration& calibration, double rms_px) override;
  std::string keep_alignments(std::span<const model::SpaamCorrespondence> alignments) override;

 private:
  std::filesystem::path file_;
};

// The method the store records for a run accepted on the box.
inline constexpr const char* kMethod = "spaam-guided";
// How long the end of a run stays on the display, µs of capture time.
inline constexpr int64_t kResultShownUs = 5'000'000;

// The crosshair pixels: the config's, or 8 on a 4×2 grid at 1/8, 3/8, 5/8, 7/8 of the
// width and 1/4, 3/4 of the height, along the top row left to right and back along the
// bottom row, so that the "closer" and "farther" of alternate targets (see the guidance)
// fall in a checkerboard: points off every plane, which the DLT needs.
std::vector<Eigen::Vector2i> target_pixels(const config::RecalibrationConfig& config, int width,
                                           int height);
// Why the config's targets do not fit a width × height display ("" when they do): the
// first target outside it, named as recalibration.targets_px[i].
std::string targets_problem(const config::RecalibrationConfig& config, int width, int height);

// A request's answer for the control socket: whether it was taken, and what to say.
struct Reply {
  bool ok = false;
  std::string message;
};

enum class Phase { kIdle, kAligning };

struct Progress {
  Phase phase = Phase::kIdle;
  int target = 0;  // 1-based, while aligning
  int targets = 0;
  Eigen::Vector2i target_px = Eigen::Vector2i::Zero();
  int refused = 0;   // confirmations of this run refused so far
  std::string last;  // how the last run ended: "accepted: …", "discarded: …", "cancelled: …"
};

class GuidedSpaam final : public FrameGuide {
 public:
  // The config's targets must fit the display (targets_problem); throws ostd::Error
  // otherwise. `sink` and `log` must outlive this object.
  GuidedSpaam(const config::RecalibrationConfig& config, int display_width, int display_height,
              CalibrationSink& sink, std::ostream& log);

  // From any thread: queued for the next observation. Refused when they cannot apply
  // (a start while one runs, a confirm or cancel with none), with what to do instead.
  Reply request_start(const std::string& by);
  Reply request_confirm(const std::string& by);
  Reply request_cancel(const std::string& by);
  // A press of buttons.recalibrate: a long one starts, or cancels a running run; a short
  // one confirms the target while one runs, and is nothing otherwise.
  void button(controls::PressKind kind);

  void observe(const Observation& observation, const model::Calibration& in_use) override;
  Guidance guidance() const override;
  Progress progress() const;
  // The alignments confirmed so far in this run (for tests and the report).
  std::vector<model::SpaamCorrespondence> alignments() const;

 private:
  enum class Action { kStart, kConfirm, kCancel, kLongPress, kShortPress };
  struct Request {
    Action action;
    std::string by;
  };
  bool running_or_starting_locked() const;
  // Carried out under the lock; what to log is collected and written after it, since a
  // log line may take the daemon's own locks.
  void start_locked(const Request& r, const model::Calibration& in_use, int64_t t_us);
  void confirm_locked(const Request& r, const Observation& observation, int64_t t_us);
  void end_locked(const std::string& shown, const std::string& last, int64_t t_us);
  void finish_locked(int64_t t_us);
  std::string aligning_text_locked() const;

  std::vector<Eigen::Vector2i> targets_;
  double max_rms_px_;
  Eigen::Vector3d point_mm_;
  std::string point_name_;  // "the marker's centre" or "the marked point"
  CalibrationSink& sink_;
  std::ostream& log_;

  mutable std::mutex mutex_;  // guards everything below
  std::deque<Request> requests_;
  Phase phase_ = Phase::kIdle;
  model::Calibration base_;  // the calibration in force when the run started
  std::vector<model::SpaamCorrespondence> alignments_;
  std::size_t target_ = 0;
  int refused_ = 0;
  std::string note_;  // why the last confirmation was refused, until the next one
  std::string result_text_;
  int64_t result_until_us_ = 0;
  int64_t now_us_ = 0;  // capture time of the last observation
  std::string last_;
  std::vector<std::string> log_lines_;
};

}  // namespace ostd::recalibration
