#include "daemon/runtime/frame_loop.hpp"

#include <array>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <system_error>
#include <thread>
#include <utility>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"
#include "daemon/model/transform.hpp"
#include "daemon/runtime/calibration_watcher.hpp"
#include "daemon/runtime/latency_stats.hpp"
#include "daemon/runtime/render_quality.hpp"
#include "daemon/sessions/replay.hpp"
#include "daemon/tracking/pose_filter.hpp"

namespace ostd::runtime {
namespace {

// Whole-run latency distribution in 10 µs bins up to 1 s: a fixed size however long
// the daemon runs, unlike a list of samples.
class LatencyHistogram {
 public:
  void add(int64_t us) {
    const int64_t bin = us < 0 ? 0 : us / kBinUs;
    ++bins_[static_cast<std::size_t>(bin < kBins ? bin : kBins - 1)];
    ++count_;
  }
  int64_t percentile(double q) const {
    if (count_ == 0) return 0;
    const auto target = static_cast<uint64_t>(std::llround(q * static_cast<double>(count_)));
    uint64_t seen = 0;
    for (std::size_t i = 0; i < bins_.size(); ++i) {
      seen += bins_[i];
      if (seen >= target && seen > 0) return static_cast<int64_t>(i) * kBinUs + kBinUs / 2;
    }
    return static_cast<int64_t>(kBins) * kBinUs;
  }

 private:
  static constexpr int64_t kBinUs = 10;
  static constexpr int64_t kBins = 100000;
  std::array<uint64_t, kBins> bins_{};
  uint64_t count_ = 0;
};

// Weight of a new frame in the running latency estimate used for prediction: about the
// last ten frames, so a change of load is followed within a third of a second.
constexpr double kLatencyWeight = 0.1;

double ms(int64_t us) {
  return static_cast<double>(us) / 1000.0;
}

struct IntervalCounts {
  uint64_t frames = 0;
  uint64_t tracked = 0;
  uint64_t low_confidence = 0;
  uint64_t rejected = 0;
  uint64_t tool_tracked = 0;
};

void print_status(std::ostream& out, double interval_s, const IntervalCounts& n, uint64_t dropped,
                  Stages& stages, bool has_tool) {
  const char* state = "lost";
  if (n.tracked > 0) state = n.low_confidence * 2 > n.tracked ? "low confidence" : "tracking";
  char line[512];
  std::snprintf(
      line, sizeof line,
      "ostd: %.1f fps | %s %llu/%llu (low confidence %llu, rejected %llu) | latency p50 %.1f ms "
      "p99 "
      "%.1f ms | detect %.2f pose %.2f filter %.2f render %.2f present %.2f ms | "
      "dropped %llu",
      static_cast<double>(n.frames) / interval_s, state, static_cast<unsigned long long>(n.tracked),
      static_cast<unsigned long long>(n.frames), static_cast<unsigned long long>(n.low_confidence),
      static_cast<unsigned long long>(n.rejected), ms(stages.latency.percentile(0.5)),
      ms(stages.latency.percentile(0.99)), ms(stages.detect.percentile(0.5)),
      ms(stages.pose.percentile(0.5)), ms(stages.filter.percentile(0.5)),
      ms(stages.render.percentile(0.5)), ms(stages.present.percentile(0.5)),
      static_cast<unsigned long long>(dropped));
  out << line;
  // The handpiece's share after the rest, so that a reader of the older line still reads it.
  if (has_tool) out << " | tool " << n.tool_tracked << "/" << n.frames;
  out << std::endl;
}

// What the display says while the camera is down: the reason in capitals on the first
// line, so it reads at a glance, and which device and how far the recovery is below.
std::string no_camera_text(const capture::CameraDown& down) {
  std::string reason = capture::to_string(down.fault);
  for (char& c : reason) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  const size_t colon = down.message.find(": ");
  std::string device = colon == std::string::npos ? down.message : down.message.substr(0, colon);
  // The attempt to come, as the journal names it.
  return "NO CAMERA: " + reason + "\n" + device + " - attempt " + std::to_string(down.attempt + 1) +
         " of " + std::to_string(down.max_attempts);
}

}  // namespace

std::string frame_size_problem(const cv::Mat& frame, const model::Calibration& calibration,
                               const std::string& source) {
  if (frame.cols == calibration.image_width && frame.rows == calibration.image_height) return {};
  return source + " delivered a " + std::to_string(frame.cols) + "x" + std::to_string(frame.rows) +
         " frame, but the calibration is for " + std::to_string(calibration.image_width) + "x" +
         std::to_string(calibration.image_height) + ": not tracked";
}

recalibration::Observation recalibration_observation(const tracking::TrackResult& tracked,
                                                     const std::string& size_problem,
                                                     int64_t t_capture_us) {
  recalibration::Observation o;
  o.t_capture_us = t_capture_us;
  if (!size_problem.empty()) {
    o.problem = "the camera's frames are not the calibration's size";
  } else if (!tracked.detected) {
    o.problem = "the marker is not in view";
  } else if (!tracked.verified) {
    o.problem = "the marker's pose does not fit the picture";
  } else if (tracked.ambiguous) {
    // The planar ambiguity's two poses put the marked point in two places.
    o.problem = "the marker's pose is unsure (tilt the head a little)";
  } else {
    o.T_cam_marker = tracked.T_cam_marker;
  }
  return o;
}

void write_png_atomically(const std::filesystem::path& file, const cv::Mat& rgba) {
  cv::Mat bgra;
  cv::cvtColor(rgba, bgra, cv::COLOR_RGBA2BGRA);
  // imwrite picks the encoder by extension, so the temporary name ends in .png too.
  const std::filesystem::path tmp =
      file.parent_path() / ("." + file.filename().string() + ".tmp.png");
  bool written = false;
  try {
    written = cv::imwrite(tmp.string(), bgra);
  } catch (const cv::Exception& e) {
    throw Error(file.string() + ": cannot write PNG: " + e.what());
  }
  if (!written)
    throw Error(file.string() + ": cannot write PNG (is the folder there and writable?)");
  std::error_code ec;
  std::filesystem::rename(tmp, file, ec);
  if (ec) throw Error(file.string() + ": cannot write PNG: " + ec.message());
}

namespace {

// One picture's draw and present time to the scan's quality; a change (and, once, a
// budget the lowest quality cannot keep) goes to the journal.
void adjust_quality(RenderQuality& quality, overlay::VolumeRenderer& scan, int64_t draw_us,
                    std::ostream* status, bool& floor_logged) {
  const std::optional<QualityLevel> next = quality.add(draw_us);
  char line[240];
  if (next) {
    scan.set_resolution_scale(next->resolution_scale);
    scan.set_step_voxels(next->step_voxels);
    std::snprintf(line, sizeof line,
                  "ostd: a picture with the scan takes %.1f ms against its budget of %.1f ms: "
                  "ray casting at %.2f of the display's resolution, step %.2f voxels",
                  quality.last_median_us() / 1000, quality.budget_us() / 1000,
                  static_cast<double>(next->resolution_scale),
                  static_cast<double>(next->step_voxels));
    if (status != nullptr) *status << line << std::endl;
    floor_logged = false;
  } else if (quality.at_floor() && !floor_logged) {
    std::snprintf(line, sizeof line,
                  "ostd: a picture with the scan takes %.1f ms against its budget of %.1f ms at "
                  "the lowest quality; the frame rate will drop (crop the scan with roi_min_mm "
                  "and roi_max_mm, or lower max_side)",
                  quality.last_median_us() / 1000, quality.budget_us() / 1000);
    if (status != nullptr) *status << line << std::endl;
    floor_logged = true;
  }
}

// The journal hears when the picture stops reaching the display, and when it is back; the
// loop goes on either way (tracking, buttons, reloads), so nothing waits for the cable.
void note_output(const overlay::Display& display, std::ostream* status, std::string& last) {
  std::string problem = display.output_problem();
  if (problem == last) return;
  if (status != nullptr) {
    *status << "ostd: display: "
            << (problem.empty() ? "the picture is shown again: " + display.describe() : problem)
            << std::endl;
  }
  last = std::move(problem);
}

}  // namespace

LoopSummary run_frame_loop(capture::FrameSource& source, tracking::MarkerTracker& initial_tracker,
                           const model::Calibration& initial_calibration, overlay::Display& display,
                           overlay::Renderer& renderer, const LoopOptions& options,
                           const std::atomic<bool>& stop) {
  model::Calibration calibration = initial_calibration;
  tracking::MarkerTracker* tracker = &initial_tracker;
  std::unique_ptr<tracking::MarkerTracker> reloaded_tracker;

  LoopSummary summary;
  Stages stages;
  auto histogram = std::make_unique<LatencyHistogram>();
  const bool paced = options.pace_fps > 0.0 && !source.is_live();
  const auto period_us = paced ? static_cast<int64_t>(1e6 / options.pace_fps) : 0;
  const auto status_period_us = static_cast<int64_t>(options.status_interval_s * 1e6);

  const int64_t t_start = monotonic_us();
  int64_t t_status = t_start;
  int64_t t_next_frame = t_start;
  IntervalCounts interval;
  tracking::PoseFilter filter(tracking::filter_options(options.filter));
  tracking::PoseFilter tool_filter(tracking::filter_options(options.filter));
  double latency_estimate_us = 0;  // running capture → presented latency, for prediction

  const std::string source_name = source.describe();
  cv::Size refused_size;  // the size of the last frame refused for its size, to log once
  // The scan's quality, kept within its budget (render_quality.hpp).
  std::optional<RenderQuality> quality;
  bool floor_logged = false;
  if (overlay::VolumeRenderer* scan = renderer.volume();
      scan != nullptr && options.scan_budget_us > 0) {
    quality.emplace(QualityLevel{scan->resolution_scale(), scan->step_voxels()},
                    options.scan_budget_us);
  }
  std::string output_problem;  // the display's, as last told to the journal
  std::string down_message;    // while the camera is down: what the display says
  display.make_current();
  while (!stop.load(std::memory_order_relaxed)) {
    if (options.frames > 0 && summary.frames >= static_cast<uint64_t>(options.frames)) break;
    if (paced) {
      const int64_t now = monotonic_us();
      if (now < t_next_frame) {
        std::this_thread::sleep_for(std::chrono::microseconds(t_next_frame - now));
      } else if (now - t_next_frame > period_us) {
        // Behind by more than a frame: start the schedule again from now instead of
        // handing out a burst of frames to catch up, as a camera would not either.
        t_next_frame = now;
      }
      t_next_frame += period_us;
    }

    // Before the capture, so that the rare frame that loads a new file does not count the
    // load in its latency.
    if (options.calibration_reloader != nullptr) {
      if (std::optional<CalibrationUpdate> update =
              options.calibration_reloader->poll(calibration)) {
        calibration = std::move(update->calibration);
        if (options.on_event)
          options.on_event({monotonic_us(), summary.frames + summary.no_camera, "reload",
                            std::move(update->description)});
        if (update->tracker) {
          reloaded_tracker = std::move(update->tracker);
          tracker = reloaded_tracker.get();
        }
      }
    }

    const int64_t t_wait = monotonic_us();
    std::optional<capture::Frame> frame = source.next();
    if (!frame) break;  // a finite source is done
    const double brightness = options.poll_devices ? options.poll_devices() : options.brightness;
    if (frame->down) {
      // No picture: the camera is down and its source is opening it again. The display
      // says why instead of showing nothing, and nothing of the case is drawn.
      sessions::FrameSample sample;
      sample.frame = summary.frames + summary.no_camera;
      sample.t_capture_us = monotonic_us();
      sample.jaw.state = sessions::BodyState::kNoCamera;
      sample.tool.state = sessions::BodyState::kNoCamera;
      sample.brightness = brightness;
      // Drawn from the record and the message, as a replay draws it from the record and
      // the message's event.
      overlay::DrawParams down = sessions::recorded_draw_params(sample, calibration);
      down.message = no_camera_text(*frame->down);
      if (down.message != down_message) {
        if (options.on_event)
          options.on_event({sample.t_capture_us, sample.frame, "no-camera", down.message});
        down_message = down.message;
      }
      if (options.drill_guide != nullptr &&
          options.drill_guide->camera_down() == guidance::NerveAlarm::Change::kCleared &&
          options.on_event) {
        options.on_event({sample.t_capture_us, sample.frame, "alarm-off",
                          "no camera: where the tip is is not known"});
      }
      if (options.recalibration_guide != nullptr) {
        // A confirmation now has no frame to be resolved with: it is refused.
        recalibration::Observation none;
        none.t_capture_us = monotonic_us();
        none.problem = "no camera";
        options.recalibration_guide->observe(none, calibration);
      }
      renderer.draw(down);
      const int64_t t_down_shown = display.present();
      note_output(display, options.status, output_problem);
      if (options.on_frame) {
        sample.t_present_us = output_problem.empty() ? t_down_shown : 0;
        options.on_frame(sample, nullptr);
      }
      ++summary.no_camera;
      if (!options.png.empty() && options.png_every > 0 &&
          summary.no_camera % static_cast<uint64_t>(options.png_every) == 0) {
        write_png_atomically(options.png, display.read_pixels());
      }
      const int64_t now = monotonic_us();
      if (options.status != nullptr && now - t_status >= status_period_us) {
        *options.status << "ostd: no camera: " << capture::to_string(frame->down->fault) << " ("
                        << frame->down->attempt << " of " << frame->down->max_attempts
                        << " attempts failed)" << std::endl;
        t_status = now;
      }
      continue;
    }
    stages.wait.add(monotonic_us() - t_wait);
    if (!down_message.empty()) {
      if (options.on_event)
        options.on_event({frame->t_capture_us, summary.frames + summary.no_camera, "camera",
                          "the camera is back: " + source_name});
      down_message.clear();
    }

    // A frame of another size than the calibration's is never tracked; the journal hears
    // of it when the size changes, not every frame.
    tracking::TrackResult tracked;
    tracking::TrackResult tool_tracked;
    bool rejected = false;
    const std::string size_problem = frame_size_problem(frame->gray, calibration, source_name);
    if (!size_problem.empty()) {
      rejected = true;
      if (frame->gray.size() != refused_size && options.status != nullptr) {
        *options.status << "ostd: " << size_problem << std::endl;
      }
      refused_size = frame->gray.size();
    } else {
      refused_size = cv::Size();
      tracked = tracker->track(frame->gray, frame->t_capture_us);
      if (tracker->has_tool()) tool_tracked = tracker->tool_result();
      stages.detect.add(tracked.detect_us);
      stages.pose.add(tracked.pose_us);
      rejected = tracked.detected && !tracked.verified;
      if (options.after_tracking) options.after_tracking(*frame, tracked, source);
    }

    // The filtered pose, predicted to when this frame will be on the display: an optical
    // see-through display shows the real jaw without delay, so the overlay must be drawn
    // where the jaw will be, not where it was at the capture.
    const int64_t t_filter = monotonic_us();
    // What this picture shows, as the session records it; the drawing is made from the
    // record (sessions::recorded_draw_params), so that a replay draws the same picture.
    sessions::FrameSample sample;
    sample.frame = summary.frames + summary.no_camera;
    sample.t_capture_us = frame->t_capture_us;
    sample.brightness = brightness;
    sample.tool.state = sessions::BodyState::kLost;
    const bool drawn = tracked.detected && tracked.verified;
    std::optional<Eigen::Matrix4d> T_cam_case, T_cam_tool;  // filtered, at the capture
    if (drawn) {
      // After a jump the previous poses are another pose's: nothing to smooth with.
      if (!tracked.continued) filter.reset();
      T_cam_case = filter.update(tracked.T_cam_marker, frame->t_capture_us);
      const auto shown_at = frame->t_capture_us + static_cast<int64_t>(latency_estimate_us);
      sample.jaw.state =
          tracked.ambiguous ? sessions::BodyState::kLowConfidence : sessions::BodyState::kTracking;
      sample.jaw.T_cam_body = tracked.T_cam_marker;
      sample.T_cam_case_drawn = filter.predict(shown_at);
    }
    if (tracker->has_tool() && tool_tracked.detected && tool_tracked.verified) {
      // The tool's pose has a filter and a state of its own: either body may be lost alone.
      if (!tool_tracked.continued) tool_filter.reset();
      T_cam_tool = tool_filter.update(tool_tracked.T_cam_marker, frame->t_capture_us);
      sample.tool.state = tool_tracked.ambiguous ? sessions::BodyState::kLowConfidence
                                                 : sessions::BodyState::kTracking;
      sample.tool.T_cam_body = tool_tracked.T_cam_marker;
      ++summary.tool_tracked;
      ++interval.tool_tracked;
    }
    const config::CasePlan* plan = nullptr;
    if (options.drill_guide != nullptr) {
      plan = options.drill_guide->plan();
      const guidance::NerveAlarm::Change change = options.drill_guide->update(
          sample, T_cam_case ? &*T_cam_case : nullptr, T_cam_tool ? &*T_cam_tool : nullptr);
      if (change != guidance::NerveAlarm::Change::kNone && options.on_event) {
        char detail[96];
        std::snprintf(detail, sizeof detail, "the tip %.2f mm from the nerve (margin %.2f mm)",
                      sample.guidance->nerve_mm, plan->safety_margin_mm);
        options.on_event({frame->t_capture_us, sample.frame,
                          change == guidance::NerveAlarm::Change::kFired ? "alarm-on" : "alarm-off",
                          detail});
      }
    }
    overlay::DrawParams params = sessions::recorded_draw_params(sample, calibration, plan);
    if (options.recalibration_guide != nullptr) {
      options.recalibration_guide->observe(
          recalibration_observation(tracked, size_problem, frame->t_capture_us), calibration);
      recalibration::Guidance guidance = options.recalibration_guide->guidance();
      params.crosshair_px = guidance.crosshair_px;
      params.hide_case = guidance.hide_case;
      if (!guidance.message.empty()) {
        params.message = std::move(guidance.message);
        params.message_at_bottom = guidance.message_at_bottom;
      }
    }
    const int64_t t_render = monotonic_us();
    stages.filter.add(t_render - t_filter);
    renderer.draw(params);
    const int64_t t_present = monotonic_us();
    stages.render.add(t_present - t_render);
    const int64_t t_shown = display.present();
    const int64_t t_presented = monotonic_us();
    note_output(display, options.status, output_problem);
    if (output_problem.empty()) {
      stages.present.add(t_presented - t_present);
      if (quality && drawn)
        adjust_quality(*quality, *renderer.volume(), t_presented - t_render, options.status,
                       floor_logged);
      const int64_t latency = t_shown - frame->t_capture_us;
      stages.latency.add(latency);
      histogram->add(latency);
      latency_estimate_us =
          latency_estimate_us == 0
              ? static_cast<double>(latency)
              : latency_estimate_us + kLatencyWeight * (latency - latency_estimate_us);
    } else {
      ++summary.not_shown;
    }
    if (options.on_frame) {
      sample.t_present_us = output_problem.empty() ? t_shown : 0;
      options.on_frame(sample, &*frame);
    }

    ++summary.frames;
    ++interval.frames;
    summary.rejected += rejected;
    interval.rejected += rejected;
    if (drawn) {
      ++summary.tracked;
      ++interval.tracked;
      if (params.state == overlay::TrackingState::kLowConfidence) {
        ++summary.low_confidence;
        ++interval.low_confidence;
      }
    }
    if (!options.png.empty() && options.png_every > 0 &&
        summary.frames % static_cast<uint64_t>(options.png_every) == 0) {
      write_png_atomically(options.png, display.read_pixels());
    }

    if (options.after_frame) {
      summary.dropped = source.dropped();
      options.after_frame(summary);
    }

    const int64_t now = monotonic_us();
    if (options.status != nullptr && now - t_status >= status_period_us) {
      print_status(*options.status, static_cast<double>(now - t_status) / 1e6, interval,
                   source.dropped(), stages, tracker->has_tool());
      stages.clear();
      interval = {};
      t_status = now;
    }
  }

  if (!options.png.empty() && summary.frames > 0) {
    write_png_atomically(options.png, display.read_pixels());
  }
  summary.dropped = source.dropped();
  summary.latency_p50_us = histogram->percentile(0.5);
  summary.latency_p99_us = histogram->percentile(0.99);
  summary.seconds = static_cast<double>(monotonic_us() - t_start) / 1e6;
  return summary;
}

}  // namespace ostd::runtime
