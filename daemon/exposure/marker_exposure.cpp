#include "daemon/exposure/marker_exposure.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/common/aruco_dictionary.hpp"
#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"

namespace ostd::exposure {
namespace {

// Samples per side of the marker, for the white and for the black: enough that the
// percentiles are steady under sensor noise, few enough to cost nothing per frame.
constexpr int kSamplesPerSide = 12;
// A white whose samples clip in more than this share reads lower than it is: the loop
// then darkens by at least kClippedStep, since the true level is unknown.
constexpr double kClippedShare = 0.02;
constexpr double kClippedStep = 0.7;
// The white is brightened only below this share of its target, so noise within the band
// never moves the exposure (a camera that hunts is worse than one a little off target).
constexpr double kDimShare = 0.85;
// Corrections smaller than this are not made; larger ones are cut to this range per
// frame, so one bad measurement (a hand over the marker) cannot swing the picture.
constexpr double kMinChange = 0.05;
constexpr double kMaxFactor = 4.0;
// Frames after a change before measuring again: a camera applies a new exposure one or
// two frames later, and a frame taken before would be corrected twice. Counted in
// frames handed out and, since the loop may see only every few frames the camera takes,
// in frame intervals of capture time too.
constexpr int kSettleFrames = 2;
constexpr double kSettleIntervals = 3.0;
// At most one journal line per this many microseconds about the loop's corrections.
constexpr int64_t kLogPeriodUs = 2000000;

double percentile(std::vector<double>& v, double q) {
  const auto k = static_cast<std::ptrdiff_t>(std::lround(q * static_cast<double>(v.size() - 1)));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[static_cast<size_t>(k)];
}

std::string number(double v) {
  char s[32];
  std::snprintf(s, sizeof s, "%.4g", v);
  return s;
}

}  // namespace

int marker_cells(const std::string& dictionary) {
  const cv::Ptr<cv::aruco::Dictionary> d =
      cv::aruco::getPredefinedDictionary(aruco_dictionary_id(dictionary));
  return d->markerSize + 2;  // the bits and a border of one cell on each side
}

std::optional<MarkerLevels> measure_marker(const cv::Mat& gray,
                                           const std::array<cv::Point2f, 4>& corners, int cells) {
  if (gray.empty() || gray.type() != CV_8UC1 || cells < 3) return std::nullopt;
  // Marker cells → image: the outer corners of the black border, in ArUco order.
  const auto n = static_cast<float>(cells);
  const cv::Point2f square[4] = {{0, 0}, {n, 0}, {n, n}, {0, n}};
  const cv::Point2f image[4] = {corners[0], corners[1], corners[2], corners[3]};
  const cv::Matx33d H = cv::getPerspectiveTransform(square, image);

  std::vector<cv::Point2f> white_at, black_at;
  for (int i = 0; i < kSamplesPerSide; ++i) {
    // Along each side, away from the corners, where the quiet zone of a marker printed
    // near the edge of its card is narrowest.
    const double t = 1.0 + (n - 2.0) * (i + 0.5) / kSamplesPerSide;
    for (const double inset : {-0.5, 0.5}) {  // half a cell outside, and mid-border
      auto& out = inset < 0 ? white_at : black_at;
      const double lo = inset, hi = n - inset;
      out.emplace_back(static_cast<float>(t), static_cast<float>(lo));  // top side
      out.emplace_back(static_cast<float>(hi), static_cast<float>(t));  // right side
      out.emplace_back(static_cast<float>(t), static_cast<float>(hi));  // bottom side
      out.emplace_back(static_cast<float>(lo), static_cast<float>(t));  // left side
    }
  }
  auto sample = [&](const std::vector<cv::Point2f>& at) {
    std::vector<cv::Point2f> px;
    cv::perspectiveTransform(at, px, H);
    std::vector<double> values;
    for (const cv::Point2f& p : px) {
      if (!(p.x >= 0 && p.y >= 0 && p.x <= gray.cols - 1.0f && p.y <= gray.rows - 1.0f)) continue;
      // Bilinear, so a sub-pixel shift of the corners does not jump a sample by a pixel.
      const int x = std::min(static_cast<int>(p.x), gray.cols - 2);
      const int y = std::min(static_cast<int>(p.y), gray.rows - 2);
      const double fx = p.x - x, fy = p.y - y;
      const double v = (1 - fx) * (1 - fy) * gray.at<uint8_t>(y, x) +
                       fx * (1 - fy) * gray.at<uint8_t>(y, x + 1) +
                       (1 - fx) * fy * gray.at<uint8_t>(y + 1, x) +
                       fx * fy * gray.at<uint8_t>(y + 1, x + 1);
      values.push_back(v);
    }
    return values;
  };
  std::vector<double> white = sample(white_at), black = sample(black_at);
  const size_t needed = white_at.size() / 2;
  if (white.size() < needed || black.size() < needed) return std::nullopt;
  MarkerLevels m;
  m.samples = static_cast<int>(std::min(white.size(), black.size()));
  m.clipped = static_cast<double>(
                  std::count_if(white.begin(), white.end(), [](double v) { return v >= 254.5; })) /
              static_cast<double>(white.size());
  m.white = percentile(white, 0.95);
  m.black = percentile(black, 0.10);
  return m;
}

ExposureLoop::ExposureLoop(const config::ExposureConfig& config, int marker_cells,
                           std::ostream& log)
    : config_(config), cells_(marker_cells), log_(log) {}

void ExposureLoop::on_open(capture::FrameSource& source) {
  if (config_.mode == "camera") return;
  capture::CameraControls* controls = source.controls();
  if (controls == nullptr || (!controls->exposure_us() && !controls->gain())) {
    if (!warned_no_controls_) {
      log_ << "ostd: exposure: " << source.describe()
           << " has no exposure or gain control; exposure." << config_.mode << " cannot act on it"
           << std::endl;
      warned_no_controls_ = true;
    }
    return;
  }
  const bool first = exposure_us_ == 0 && gain_ == 0;
  if (first) {
    // Where the camera stands, unless the config says where to start.
    if (const auto e = controls->exposure_us()) exposure_us_ = e->value;
    if (const auto g = controls->gain()) gain_ = g->value;
    if (config_.exposure_us > 0) exposure_us_ = config_.exposure_us;
    if (config_.gain > 0) gain_ = config_.gain;
    base_gain_ = gain_;
  }
  // A reopened camera may have forgotten: set again what was set or reached before.
  try {
    const bool manual = config_.mode == "manual";
    if (controls->exposure_us() && (config_.exposure_us > 0 || (!manual && !first))) {
      controls->set_exposure_us(exposure_us_);
      exposure_us_ = controls->exposure_us()->value;
    }
    if (controls->gain() && (config_.gain > 0 || (!manual && !first))) {
      controls->set_gain(gain_);
      gain_ = controls->gain()->value;
    }
  } catch (const Error& e) {
    log_ << "ostd: exposure: " << e.what() << std::endl;
  }
  log_ << "ostd: exposure " << config_.mode << ": " << controls->describe() << "; now "
       << (controls->exposure_us() ? "exposure " + number(exposure_us_) + " us" : std::string())
       << (controls->exposure_us() && controls->gain() ? ", " : "")
       << (controls->gain() ? "gain " + number(gain_) : std::string()) << std::endl;
  settle_frames_ = kSettleFrames;
  changed_us_ = monotonic_us();
}

void ExposureLoop::update(const capture::Frame& frame, const tracking::TrackResult& tracked,
                          capture::FrameSource& source) {
  if (last_capture_us_ > 0 && frame.t_capture_us > last_capture_us_) {
    const auto dt = static_cast<double>(frame.t_capture_us - last_capture_us_);
    frame_interval_us_ += 0.1 * (std::min(dt, 1e6) - frame_interval_us_);
  }
  last_capture_us_ = frame.t_capture_us;
  if (!tracked.detected) return;  // nothing to measure: hold the settings
  levels_ = measure_marker(frame.gray, tracked.corners, cells_);
  if (config_.mode != "marker" || !levels_) return;
  if (settle_frames_ > 0) --settle_frames_;
  const auto settle_us = static_cast<int64_t>(kSettleIntervals * frame_interval_us_);
  if (settle_frames_ > 0 || frame.t_capture_us < changed_us_ + settle_us) return;
  capture::CameraControls* controls = source.controls();
  if (controls == nullptr) return;

  const MarkerLevels& m = *levels_;
  const double white = std::max(m.white, 1.0);
  double factor = 1.0;
  if (m.clipped > kClippedShare || m.white > config_.white_limit) {
    factor = config_.white_target / white;
    if (m.clipped > kClippedShare) factor = std::min(factor, kClippedStep);
  } else if (m.white < kDimShare * config_.white_target || m.black < config_.noise_floor) {
    // Brighter: the white up to its target, or further when the black is lost in the
    // noise — but never so far that the white reaches its limit.
    double want = config_.white_target / white;
    if (m.black < config_.noise_floor) {
      want = std::max(want, config_.noise_floor / std::max(m.black, 1.0));
    }
    const double room = 0.98 * config_.white_limit / white;
    factor = std::min(want, room);
  }
  factor = std::clamp(factor, 1.0 / kMaxFactor, kMaxFactor);
  if (std::abs(factor - 1.0) < kMinChange) return;
  apply(*controls, factor);
}

void ExposureLoop::apply(capture::CameraControls& controls, double factor) {
  const std::optional<capture::ControlRange> er = controls.exposure_us();
  const std::optional<capture::ControlRange> gr = controls.gain();
  double exposure = exposure_us_, gain = gain_;
  // Gain is taken as linear in its units; from 0 it starts at 1.
  const double gain_unit = gr ? std::max({gr->min, gr->step, 1.0}) : 1.0;
  if (er) {
    const double longest = std::max(er->min, std::min(er->max, config_.max_exposure_us));
    if (factor > 1.0) {
      // Longer exposure first (no added noise), up to the motion-blur limit; then gain.
      const double next = std::clamp(exposure * factor, er->min, std::max(longest, exposure));
      const double rest = factor * exposure / std::max(next, 1e-9);
      exposure = next;
      if (gr && rest > 1.0 + kMinChange) {
        gain = std::min(gr->max, std::max(gain, gain_unit) * rest);
      }
    } else {
      // Darker: the gain back down to where it started first, then shorter exposure.
      double rest = factor;
      if (gr && gain > base_gain_) {
        const double next = std::max(base_gain_, gain * factor);
        rest = factor * gain / next;
        gain = next;
      }
      exposure = std::max(er->min, exposure * rest);
    }
  } else if (gr) {
    gain = std::clamp(std::max(gain, gain_unit) * factor, std::max(gr->min, gain_unit), gr->max);
  }
  try {
    if (er && exposure != exposure_us_) {
      controls.set_exposure_us(exposure);
      exposure_us_ = controls.exposure_us()->value;
    }
    if (gr && gain != gain_) {
      controls.set_gain(gain);
      gain_ = controls.gain()->value;
    }
  } catch (const Error& e) {
    log_ << "ostd: exposure: " << e.what() << std::endl;
    return;
  }
  ++changes_;
  settle_frames_ = kSettleFrames;
  const int64_t now = monotonic_us();
  changed_us_ = now;
  if (now - last_log_us_ >= kLogPeriodUs) {
    last_log_us_ = now;
    log_ << "ostd: exposure: marker white " << number(levels_->white) << " black "
         << number(levels_->black) << " clipped " << number(100 * levels_->clipped) << " % -> "
         << (er ? "exposure " + number(exposure_us_) + " us " : std::string())
         << (gr ? "gain " + number(gain_) : std::string()) << std::endl;
  }
}

}  // namespace ostd::exposure
