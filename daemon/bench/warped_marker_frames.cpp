#include "daemon/bench/warped_marker_frames.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <Eigen/Geometry>
#include <opencv2/aruco.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/common/aruco_dictionary.hpp"
#include "daemon/common/error.hpp"

namespace ostd::bench {
namespace {

// OpenCV's five-coefficient lens, written out here rather than taken from model::Distortion
// so that a mistake there is not repeated in the frames that test it.
Eigen::Vector2d lens(const model::Distortion& d, const Eigen::Vector2d& p) {
  const double x = p.x(), y = p.y();
  const double r2 = x * x + y * y;
  const double radial = 1 + d.k1 * r2 + d.k2 * r2 * r2 + d.k3 * r2 * r2 * r2;
  return {x * radial + 2 * d.p1 * x * y + d.p2 * (r2 + 2 * x * x),
          y * radial + d.p1 * (r2 + 2 * y * y) + 2 * d.p2 * x * y};
}

// The undistorted ray whose image through the lens is the distorted point `xd`: Newton's
// method with a numerical Jacobian, from xd itself.
Eigen::Vector2d unlens(const model::Distortion& d, const Eigen::Vector2d& xd) {
  Eigen::Vector2d x = xd;
  for (int i = 0; i < 20; ++i) {
    const Eigen::Vector2d f = lens(d, x) - xd;
    if (f.norm() < 1e-12) break;
    constexpr double h = 1e-7;
    Eigen::Matrix2d J;
    J.col(0) = (lens(d, x + Eigen::Vector2d(h, 0)) - lens(d, x)) / h;
    J.col(1) = (lens(d, x + Eigen::Vector2d(0, h)) - lens(d, x)) / h;
    x -= J.inverse() * f;
  }
  return x;
}

bool is_zero(const model::Distortion& d) {
  return d.k1 == 0 && d.k2 == 0 && d.p1 == 0 && d.p2 == 0 && d.k3 == 0;
}

}  // namespace

std::filesystem::path opencv_sample_images() {
  return "/usr/share/doc/opencv-doc/examples/data";
}

const std::vector<std::string>& default_background_names() {
  static const std::vector<std::string> names = {
      "building.jpg", "fruits.jpg",     "home.jpg",         "sudoku.png", "baboon.jpg",
      "stuff.jpg",    "chessboard.png", "box_in_scene.png", "board.jpg",  "leuvenA.jpg"};
  return names;
}

std::vector<cv::Mat> load_backgrounds(const std::filesystem::path& folder, int width, int height,
                                      const std::vector<std::string>& names) {
  std::vector<cv::Mat> out;
  for (const std::string& name : names) {
    const cv::Mat photo = cv::imread((folder / name).string(), cv::IMREAD_GRAYSCALE);
    if (photo.empty()) continue;
    // Scaled to cover the frame, then cropped to it around the centre.
    const double s =
        std::max(static_cast<double>(width) / photo.cols, static_cast<double>(height) / photo.rows);
    cv::Mat scaled;
    cv::resize(photo, scaled,
               cv::Size(std::max(width, static_cast<int>(std::ceil(photo.cols * s))),
                        std::max(height, static_cast<int>(std::ceil(photo.rows * s)))),
               0, 0, s < 1 ? cv::INTER_AREA : cv::INTER_CUBIC);
    const cv::Rect crop((scaled.cols - width) / 2, (scaled.rows - height) / 2, width, height);
    out.push_back(scaled(crop).clone());
  }
  if (out.empty()) {
    throw Error("no background photographs in " + folder.string() +
                " (Debian's opencv-doc package; make deps installs it)");
  }
  return out;
}

WarpedMarkerRenderer::WarpedMarkerRenderer(const WarpedCamera& camera, const PrintedMarker& marker)
    : camera_(camera), marker_(marker) {
  const cv::Ptr<cv::aruco::Dictionary> dictionary =
      cv::aruco::getPredefinedDictionary(aruco_dictionary_id(marker.dictionary));
  const int cells = dictionary->markerSize + 2;
  // 40 texels a cell: finer than the sub-pixels of any marker these tests show.
  constexpr int kTexelsPerCell = 40;
  cv::Mat printed;
  cv::aruco::drawMarker(dictionary, marker.id, cells * kTexelsPerCell, printed, 1);
  const int quiet = static_cast<int>(std::lround(marker.quiet_cells * kTexelsPerCell));
  cv::Mat card;
  cv::copyMakeBorder(printed, card, quiet, quiet, quiet, quiet, cv::BORDER_CONSTANT,
                     cv::Scalar(255));
  // The card's value and its coverage (1 on the card) in two channels: sampled alike,
  // premultiplied, so the card's outline is as smooth as its inside.
  cv::Mat value;
  card.convertTo(value, CV_32F, 1.0 / 255.0);
  const cv::Mat planes[2] = {value, cv::Mat::ones(value.size(), CV_32F)};
  cv::merge(planes, 2, texture_);
  texels_per_mm_ = cells * kTexelsPerCell / marker.side_mm;
  card_half_mm_ = 0.5 * card.cols / texels_per_mm_;
}

Eigen::Vector2d WarpedMarkerRenderer::project(const Eigen::Matrix4d& T_cam_marker,
                                              const Eigen::Vector3d& p) const {
  const Eigen::Vector3d c =
      T_cam_marker.topLeftCorner<3, 3>() * p + T_cam_marker.topRightCorner<3, 1>();
  const Eigen::Vector2d xd =
      lens(camera_.distortion, Eigen::Vector2d(c.x() / c.z(), c.y() / c.z()));
  const model::Intrinsics& k = camera_.intrinsics;
  return {k.fx * xd.x() + k.skew * xd.y() + k.cx, k.fy * xd.y() + k.cy};
}

void WarpedMarkerRenderer::render(const Eigen::Matrix4d& T_cam_marker, const cv::Mat& background,
                                  const WarpedImaging& imaging, uint64_t seed, cv::Mat& out) {
  const int S = std::max(1, imaging.supersampling);
  const int W = camera_.width * S, H = camera_.height * S;
  const model::Intrinsics& k = camera_.intrinsics;
  if (rays_supersampling_ != S) {
    // The rays depend on the camera alone: computed once.
    rays_.create(H, W, CV_64FC2);
    const bool distorted = !is_zero(camera_.distortion);
    for (int j = 0; j < H; ++j) {
      auto* row = rays_.ptr<cv::Vec2d>(j);
      const double v = (j + 0.5) / S - 0.5;  // pixel centres are integers
      const double yd = (v - k.cy) / k.fy;
      for (int i = 0; i < W; ++i) {
        const double u = (i + 0.5) / S - 0.5;
        const Eigen::Vector2d xd((u - k.cx - k.skew * yd) / k.fx, yd);
        const Eigen::Vector2d x = distorted ? unlens(camera_.distortion, xd) : xd;
        row[i] = cv::Vec2d(x.x(), x.y());
      }
    }
    rays_supersampling_ = S;
  }

  const Eigen::Matrix3d R = T_cam_marker.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = T_cam_marker.topRightCorner<3, 1>();
  const Eigen::Vector3d n = R.col(2);
  const double nt = n.dot(t);
  map_x_.create(H, W, CV_32F);
  map_y_.create(H, W, CV_32F);
  for (int j = 0; j < H; ++j) {
    const auto* ray = rays_.ptr<cv::Vec2d>(j);
    auto* mx = map_x_.ptr<float>(j);
    auto* my = map_y_.ptr<float>(j);
    for (int i = 0; i < W; ++i) {
      const Eigen::Vector3d d(ray[i][0], ray[i][1], 1.0);
      const double nd = n.dot(d);
      const double s = nd != 0 ? nt / nd : -1;
      if (!(s > 0)) {  // the plane is behind the camera along this ray
        mx[i] = my[i] = -1e6f;
        continue;
      }
      const Eigen::Vector3d m = R.transpose() * (s * d - t);
      mx[i] = static_cast<float>((m.x() + card_half_mm_) * texels_per_mm_ - 0.5);
      my[i] = static_cast<float>((card_half_mm_ - m.y()) * texels_per_mm_ - 0.5);
    }
  }
  cv::remap(texture_, sampled_, map_x_, map_y_, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
            cv::Scalar(0, 0));
  cv::resize(background, background_, cv::Size(W, H), 0, 0, cv::INTER_LINEAR);
  hi_.create(H, W, CV_32F);
  const auto black = static_cast<float>(imaging.black);
  const auto range = static_cast<float>(imaging.white - imaging.black);
  for (int j = 0; j < H; ++j) {
    const auto* sample = sampled_.ptr<cv::Vec2f>(j);
    const auto* behind = background_.ptr<uint8_t>(j);
    auto* h = hi_.ptr<float>(j);
    for (int i = 0; i < W; ++i) {
      const float coverage = sample[i][1];
      h[i] = black * coverage + range * sample[i][0] +
             static_cast<float>(behind[i]) * (1.0f - coverage);
    }
  }
  cv::Mat lo;
  cv::resize(hi_, lo, cv::Size(camera_.width, camera_.height), 0, 0, cv::INTER_AREA);
  lo *= imaging.gain;
  if (imaging.blur_sigma_px > 0) {
    cv::GaussianBlur(lo, lo, cv::Size(0, 0), imaging.blur_sigma_px);
  }
  if (imaging.noise_sigma > 0) {
    cv::Mat noise(lo.size(), CV_32F);
    cv::RNG rng(seed);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, imaging.noise_sigma);
    lo += noise;
  }
  lo.convertTo(out, CV_8U);  // rounds and saturates
}

Eigen::Matrix4d random_marker_pose(std::mt19937_64& rng, const WarpedMarkerRenderer& renderer,
                                   const PoseRange& range) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const WarpedCamera& cam = renderer.camera();
  const model::Intrinsics& k = cam.intrinsics;
  const double half = renderer.card_half_mm();
  for (int attempt = 0; attempt < 10000; ++attempt) {
    const double tilt = range.max_tilt_deg * unit(rng) * std::numbers::pi / 180.0;
    const double axis_angle = 2 * std::numbers::pi * unit(rng);
    const double roll = 2 * std::numbers::pi * unit(rng);
    const double z =
        range.min_distance_mm + (range.max_distance_mm - range.min_distance_mm) * unit(rng);
    const double u = cam.width * unit(rng), v = cam.height * unit(rng);
    const double yd = (v - k.cy) / k.fy;
    const Eigen::Vector2d x =
        unlens(cam.distortion, Eigen::Vector2d((u - k.cx - k.skew * yd) / k.fx, yd));
    // Facing the camera: marker x along camera x, y up (camera −y), z towards the camera.
    const Eigen::Matrix3d facing = Eigen::Vector3d(1, -1, -1).asDiagonal();
    const Eigen::Matrix3d R =
        facing *
        Eigen::AngleAxisd(tilt, Eigen::Vector3d(std::cos(axis_angle), std::sin(axis_angle), 0))
            .toRotationMatrix() *
        Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    T.topLeftCorner<3, 3>() = R;
    T.topRightCorner<3, 1>() = Eigen::Vector3d(x.x() * z, x.y() * z, z);
    bool in_view = true;
    for (int c = 0; c < 4 && in_view; ++c) {
      const Eigen::Vector3d corner((c == 0 || c == 3) ? -half : half, c < 2 ? half : -half, 0);
      const Eigen::Vector2d p = renderer.project(T, corner);
      in_view = p.x() >= range.margin_px && p.y() >= range.margin_px &&
                p.x() <= cam.width - 1 - range.margin_px &&
                p.y() <= cam.height - 1 - range.margin_px;
    }
    if (in_view) return T;
  }
  throw Error("random_marker_pose: no pose with the whole card in view; widen the range");
}

const char* to_string(SequenceEvent event) {
  switch (event) {
    case SequenceEvent::kStart:
      return "start";
    case SequenceEvent::kSmooth:
      return "smooth";
    case SequenceEvent::kJump:
      return "jump";
    case SequenceEvent::kAfterDrop:
      return "after-drop";
    case SequenceEvent::kHidden:
      return "hidden";
    case SequenceEvent::kUncoveredSame:
      return "uncovered-same";
    case SequenceEvent::kUncoveredElsewhere:
      return "uncovered-elsewhere";
  }
  return "unknown";
}

namespace {

// Whether the whole card is in view, within `range`'s distances, at T.
bool in_range(const WarpedMarkerRenderer& renderer, const PoseRange& range,
              const Eigen::Matrix4d& T) {
  const WarpedCamera& cam = renderer.camera();
  const double z = T(2, 3);
  if (z < range.min_distance_mm || z > range.max_distance_mm) return false;
  const double h = renderer.card_half_mm();
  for (int c = 0; c < 4; ++c) {
    const Eigen::Vector2d p =
        renderer.project(T, Eigen::Vector3d((c == 0 || c == 3) ? -h : h, c < 2 ? h : -h, 0));
    if (!(p.x() >= range.margin_px && p.y() >= range.margin_px &&
          p.x() <= cam.width - 1 - range.margin_px && p.y() <= cam.height - 1 - range.margin_px)) {
      return false;
    }
  }
  // Not turned away further than the range allows.
  return std::acos(std::clamp(-T(2, 2), -1.0, 1.0)) <= range.max_tilt_deg * std::numbers::pi / 180;
}

Eigen::Vector3d random_direction(std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  Eigen::Vector3d d(normal(rng), normal(rng), normal(rng));
  return d.normalized();
}

}  // namespace

std::vector<SequenceFrame> event_sequence(std::mt19937_64& rng,
                                          const WarpedMarkerRenderer& renderer,
                                          const PoseRange& range, const SequenceOptions& o) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const auto period_us = static_cast<int64_t>(std::llround(1e6 / o.fps));
  Eigen::Matrix4d pose = random_marker_pose(rng, renderer, range);
  Eigen::Vector3d velocity = o.speed_mm_s * random_direction(rng);
  Eigen::Vector3d spin = o.turn_deg_s * std::numbers::pi / 180 * random_direction(rng);
  // Moves the pose smoothly by dt seconds; turns the motion around where it would leave
  // the view.
  const auto advance = [&](double dt) {
    for (int attempt = 0; attempt < 20; ++attempt) {
      Eigen::Matrix4d next = pose;
      const double angle = spin.norm() * dt;
      if (angle > 0) {
        next.topLeftCorner<3, 3>() =
            Eigen::AngleAxisd(angle, spin.normalized()).toRotationMatrix() *
            pose.topLeftCorner<3, 3>();
      }
      next.topRightCorner<3, 1>() += velocity * dt;
      if (in_range(renderer, range, next)) {
        pose = next;
        return;
      }
      velocity = o.speed_mm_s * random_direction(rng);
      spin = o.turn_deg_s * std::numbers::pi / 180 * random_direction(rng);
    }
  };
  std::vector<SequenceFrame> frames;
  int64_t t = 0, last_visible = 0;
  std::uniform_int_distribution<int> dropped(2, std::max(2, o.max_dropped));
  std::uniform_int_distribution<int> hidden(1, std::max(1, o.max_hidden));
  while (static_cast<int>(frames.size()) < o.frames) {
    SequenceFrame f;
    const double r = unit(rng);
    if (frames.empty()) {
      f.event = SequenceEvent::kStart;
    } else if (r < o.jump) {
      f.event = SequenceEvent::kJump;
      t += period_us;
      pose = random_marker_pose(rng, renderer, range);
    } else if (r < o.jump + o.drop) {
      f.event = SequenceEvent::kAfterDrop;
      const int n = dropped(rng);
      t += n * period_us;
      advance(n / o.fps);
    } else if (r < o.jump + o.drop + o.hide) {
      const int n = hidden(rng);
      for (int k = 0; k < n && static_cast<int>(frames.size()) < o.frames; ++k) {
        SequenceFrame h;
        h.event = SequenceEvent::kHidden;
        t += period_us;
        advance(1 / o.fps);
        h.t_us = t;
        frames.push_back(h);
      }
      t += period_us;
      if (unit(rng) < 0.5) {
        f.event = SequenceEvent::kUncoveredSame;
        advance(1 / o.fps);
      } else {
        f.event = SequenceEvent::kUncoveredElsewhere;
        pose = random_marker_pose(rng, renderer, range);
      }
    } else {
      f.event = SequenceEvent::kSmooth;
      t += period_us;
      advance(1 / o.fps);
    }
    if (static_cast<int>(frames.size()) >= o.frames) break;
    f.t_us = t;
    f.T_cam_marker = pose;
    f.since_previous_visible_us = frames.empty() ? 0 : t - last_visible;
    last_visible = t;
    frames.push_back(f);
  }
  return frames;
}

}  // namespace ostd::bench
