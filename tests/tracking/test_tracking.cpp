// The marker tracker on frames whose true pose is known.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/capture/frame_source.hpp"
#include "daemon/capture/sim_scene.hpp"
#include "daemon/common/error.hpp"
#include "daemon/config/config_parser.hpp"
#include "daemon/tracking/marker_tracker.hpp"

namespace ostd::tracking {
namespace {

model::Intrinsics table1() {
  model::Intrinsics k;
  k.fx = 520.7812;
  k.fy = 520.6107;
  k.cx = 330.9274;
  k.cy = 237.5057;
  k.skew = -0.1944;
  return k;
}

double rotation_error_deg(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  const Eigen::Matrix3d d = a.topLeftCorner<3, 3>().transpose() * b.topLeftCorner<3, 3>();
  return Eigen::AngleAxisd(d).angle() * 180.0 / M_PI;
}

// A marker pasted square-on into a white image, independent of the simulator: with no
// skew, f = 500 and the marker N px wide, its depth is f·S/N exactly and its centre
// follows from where it was pasted (OpenCV pixel centres are integer coordinates, so
// a block starting at column x0 has its left edge at x0 - 0.5).
TEST(MarkerTracker, RecoversThePoseOfAPastedFrontalMarker) {
  model::Intrinsics k;
  k.fx = k.fy = 500.0;
  k.cx = 319.5;
  k.cy = 239.5;
  const int n = 100;  // marker side in pixels, black border included
  const int x0 = 150;
  const int y0 = 120;
  cv::Mat image(480, 640, CV_8UC1, cv::Scalar(255));
  cv::Mat marker;
  cv::aruco::drawMarker(cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50), 0, n, marker,
                        1);
  marker.copyTo(image(cv::Rect(x0, y0, n, n)));

  config::TrackingConfig cfg;  // DICT_4X4_50, id 0, 50 mm
  MarkerTracker tracker(cfg, k, model::Distortion{});
  const TrackResult r = tracker.track(image, 0);
  ASSERT_TRUE(r.detected);
  EXPECT_EQ(r.marker_id, 0);
  const double z = k.fx * cfg.marker_size_mm / n;
  const double u_centre = x0 - 0.5 + n / 2.0;
  const double v_centre = y0 - 0.5 + n / 2.0;
  // Sharp, noise-free edges: sub-pixel corners are good to about 0.05 px (the detector's
  // refinement pulls them slightly inwards), so the marker centre's direction is good
  // to 0.05 px / f = 1e-4, and the depth to z·(2·0.05)/n ≈ 0.25 mm → 0.5 mm. The lateral
  // position in mm inherits the depth's relative error, so it is checked as a direction.
  const Eigen::Vector3d t = r.T_cam_marker.topRightCorner<3, 1>();
  EXPECT_NEAR(t.x() / t.z(), (u_centre - k.cx) / k.fx, 1e-4);
  EXPECT_NEAR(t.y() / t.z(), (v_centre - k.cy) / k.fy, 1e-4);
  EXPECT_NEAR(t.z(), z, 0.5);
  // Square-on: marker x = camera x, marker y = camera -y, marker z = camera -z.
  Eigen::Matrix4d frontal = Eigen::Matrix4d::Identity();
  frontal.topLeftCorner<3, 3>() = Eigen::Vector3d(1, -1, -1).asDiagonal();
  EXPECT_LT(rotation_error_deg(r.T_cam_marker, frontal), 2.0);
  EXPECT_LT(r.reprojection_error_px, 0.2);
}

TEST(MarkerTracker, AFrameWithoutTheMarkerIsNotDetected) {
  cv::Mat image(480, 640, CV_8UC1, cv::Scalar(128));
  MarkerTracker tracker(config::TrackingConfig{}, table1(), model::Distortion{});
  const TrackResult r = tracker.track(image, 0);
  EXPECT_FALSE(r.detected);
  EXPECT_TRUE(r.marker_ids.empty());
}

TEST(MarkerTracker, AMarkerNotOfTheCaseCarriesNoPose) {
  cv::Mat image(480, 640, CV_8UC1, cv::Scalar(255));
  cv::Mat marker;
  cv::aruco::drawMarker(cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50), 7, 120, marker,
                        1);
  marker.copyTo(image(cv::Rect(200, 150, 120, 120)));
  MarkerTracker tracker(config::TrackingConfig{}, table1(), model::Distortion{});
  const TrackResult r = tracker.track(image, 0);
  EXPECT_FALSE(r.detected);
  ASSERT_EQ(r.marker_ids.size(), 1u);
  EXPECT_EQ(r.marker_ids[0], 7);
}

TEST(MarkerTracker, UnknownDictionaryIsRefusedByName) {
  config::TrackingConfig cfg;
  cfg.dictionary = "DICT_9X9_1";
  try {
    MarkerTracker tracker(cfg, table1(), model::Distortion{});
    FAIL() << "accepted an unknown dictionary";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("DICT_9X9_1"), std::string::npos) << e.what();
  }
}

// The paper's section 5.4 on the simulator: 50 mm marker at 400 mm, Table 1 camera at
// 640×480, default sensor noise (σ = 2 grey levels) and blur (σ = 0.6 px). The marker
// is about 65 px wide. Bounds, from first-order error propagation with a corner noise
// of about 0.1 px after sub-pixel refinement, and a margin of about 5×:
// - lateral: Z·δu/f = 400·0.1/520 ≈ 0.08 mm → 0.5 mm;
// - depth: Z·δw/w ≈ 400·0.14/65 ≈ 0.9 mm → 4 mm;
// - rotation: a frontal square is the planar pose's worst case (its tilt is weakly
//   observable: δθ ≈ δu·Z/(f·S/2)·… ≈ 1–2°) → 5°.
// Issue 4 tightens these; here they catch a wrong convention, a wrong corner order or
// units, any of which give errors of centimetres or tens of degrees.
TEST(MarkerTracker, PoseOnTheSimulatedXyTableIsWithinBounds) {
  config::CameraConfig camera;
  config::SimConfig sim;
  config::TrackingConfig tracking;
  std::unique_ptr<capture::FrameSource> source =
      capture::open_source("sim:", camera, sim, tracking);
  MarkerTracker tracker(tracking, table1(), model::Distortion{});
  int frames = 0;
  double worst_lateral = 0;
  double worst_depth = 0;
  double worst_rotation = 0;
  while (std::optional<capture::Frame> frame = source->next()) {
    ASSERT_TRUE(frame->T_cam_marker_truth);
    const TrackResult r = tracker.track(frame->gray, frame->t_capture_us);
    ASSERT_TRUE(r.detected) << "frame " << frame->sequence;
    const Eigen::Matrix4d& truth = *frame->T_cam_marker_truth;
    const Eigen::Vector3d d = r.T_cam_marker.topRightCorner<3, 1>() - truth.topRightCorner<3, 1>();
    worst_lateral = std::max({worst_lateral, std::abs(d.x()), std::abs(d.y())});
    worst_depth = std::max(worst_depth, std::abs(d.z()));
    worst_rotation = std::max(worst_rotation, rotation_error_deg(r.T_cam_marker, truth));
    ++frames;
  }
  EXPECT_GT(frames, 100) << "the xy-table sweep";
  EXPECT_LT(worst_lateral, 0.5);
  EXPECT_LT(worst_depth, 4.0);
  EXPECT_LT(worst_rotation, 5.0);
  RecordProperty("worst_lateral_mm", std::to_string(worst_lateral));
  RecordProperty("worst_depth_mm", std::to_string(worst_depth));
  RecordProperty("worst_rotation_deg", std::to_string(worst_rotation));
}

// Counts the frames whose rotation is further than `flip_deg` from the truth: the
// planar ambiguity's other pose, a mirror tilt about the line of sight.
struct FlipCount {
  int frames = 0;
  int flips = 0;
  int ambiguous = 0;
  int confident_flips = 0;  // flipped and neither ambiguous nor unverified
  int late_flips = 0;       // in the second half of the frames
  int late_ambiguous = 0;
};
FlipCount count_flips(const config::SimConfig& sim, bool temporal, double flip_deg) {
  config::CameraConfig camera;
  config::TrackingConfig tracking;
  std::unique_ptr<capture::FrameSource> source =
      capture::open_source("sim:", camera, sim, tracking);
  TrackerOptions options;
  options.temporal_disambiguation = temporal;
  MarkerTracker tracker(tracking, table1(), model::Distortion{}, options);
  const int total = (4 * sim.steps + 1) * sim.frames_per_step;  // the sweep 0, −s..s, 0
  FlipCount count;
  int n = 0;
  // 30 fps apart, as a camera delivers them.
  while (std::optional<capture::Frame> frame = source->next()) {
    const TrackResult r = tracker.track(frame->gray, ++n * 33333);
    if (!r.detected) continue;
    ++count.frames;
    const bool late = n > total / 2;
    const bool flipped = rotation_error_deg(r.T_cam_marker, *frame->T_cam_marker_truth) > flip_deg;
    count.flips += flipped;
    count.ambiguous += r.ambiguous;
    count.confident_flips += flipped && r.verified && !r.ambiguous;
    count.late_flips += late && flipped;
    count.late_ambiguous += late && r.ambiguous;
  }
  return count;
}

// A small marker far away, tilted, in a noisy image: its two IPPE poses fit within the
// corner noise of each other, so taking the better-fitting one each frame (what OpenCV
// does) flips the tilt back and forth. One frame cannot tell which is right and says so;
// the frames of a marker that does not move add up their evidence until it settles.
TEST(MarkerTracker, TemporalConsistencyKeepsThePlanarAmbiguityFromFlipping) {
  config::SimConfig sim;
  sim.path = "static";
  sim.steps = 1;
  sim.frames_per_step = 8;   // 8 · (4 + 1) = 40 frames
  sim.distance_mm = 1200.0;  // the 50 mm marker is 22 px wide
  sim.center_mm = {0.0, 0.0};
  sim.tilt_deg = {5.0, 2.5, 0.0};
  sim.noise_sigma = 6.0;
  const double flip_deg = 7.5;  // the mirror pose is ~11° away; noise gives 1–3°
  const FlipCount raw = count_flips(sim, false, flip_deg);
  const FlipCount kept = count_flips(sim, true, flip_deg);
  std::printf(
      "planar ambiguity: %d of %d frames flipped without temporal consistency (%d reported "
      "ambiguous), %d of %d with it (%d reported ambiguous, %d of them in the second half)\n",
      raw.flips, raw.frames, raw.ambiguous, kept.flips, kept.frames, kept.ambiguous,
      kept.late_ambiguous);
  ASSERT_GE(raw.frames, 35);
  ASSERT_GE(kept.frames, 35);
  // The case the feature is for must occur here, or this test proves nothing.
  EXPECT_GE(raw.flips, 3) << "the set-up no longer produces ambiguous frames";
  // A frame on its own never draws the other pose as if it were sure of it.
  EXPECT_EQ(raw.confident_flips, 0);
  EXPECT_EQ(kept.confident_flips, 0);
  // The frames together settle what one frame cannot: fewer flips, fewer frames called
  // ambiguous, and once settled the pose stays.
  EXPECT_LT(kept.flips, raw.flips);
  EXPECT_LT(kept.ambiguous, raw.ambiguous);
  EXPECT_EQ(kept.late_flips, 0);
  EXPECT_EQ(kept.late_ambiguous, 0);
}

// The same marker near and turned further: the wrong pose reprojects pixels off, so the
// pose is never called ambiguous and never flips.
TEST(MarkerTracker, AClearlyTiltedMarkerIsNotAmbiguous) {
  config::SimConfig sim;
  sim.path = "static";
  sim.steps = 1;
  sim.frames_per_step = 4;  // 20 frames
  sim.center_mm = {0.0, 0.0};
  sim.tilt_deg = {30.0, 15.0, 0.0};
  const FlipCount r = count_flips(sim, true, 2.0);
  ASSERT_EQ(r.frames, 20);
  EXPECT_EQ(r.flips, 0);
  EXPECT_EQ(r.ambiguous, 0);
}

// A rigid layout of four markers around the jaw model, in the case frame's plane: the
// first is the case's 50 mm marker at the origin, three 30 mm markers sit around it.
std::vector<config::LayoutMarker> four_marker_layout() {
  const auto place = [](int id, double size, double x, double y, double rz) {
    config::LayoutMarker m;
    m.id = id;
    m.size_mm = size;
    m.T_case_marker = config::marker_from_object({x, y, 0.0}, {0.0, 0.0, rz});
    return m;
  };
  return {place(0, 50, 0, 0, 0), place(1, 30, -70, -55, 90), place(2, 30, 70, -55, 0),
          place(3, 30, 0, -110, 180)};
}

struct LayoutErrors {
  int frames = 0;
  int detected = 0;
  int min_used = 1000;
  double worst_translation_mm = 0;
  double worst_rotation_deg = 0;
  double mean_rotation_deg = 0;
};

// Tracks `frames` simulated frames of the layout; `hide` paints over the quad of that
// layout marker (its white square) with the plate's grey before tracking.
LayoutErrors track_layout(const std::vector<config::LayoutMarker>& shown,
                          const std::vector<config::LayoutMarker>& tracked_layout, int hide = -1) {
  config::CameraConfig camera;
  config::SimConfig sim;
  sim.path = "static";
  sim.steps = 1;
  sim.frames_per_step = 4;       // 20 frames
  sim.center_mm = {0.0, -40.0};  // the layout spans case y from -135 to 42 mm
  sim.tilt_deg = {20.0, -10.0, 0.0};
  config::TrackingConfig tracking;
  tracking.marker_ids = {0, 1, 2, 3};
  std::unique_ptr<capture::FrameSource> source =
      capture::open_source("sim:", camera, sim, tracking, shown);
  MarkerTracker tracker(tracking, table1(), model::Distortion{}, TrackerOptions{}, tracked_layout);
  const capture::SimCamera sim_camera = capture::SimCamera::from(sim);
  LayoutErrors e;
  while (std::optional<capture::Frame> frame = source->next()) {
    ++e.frames;
    const Eigen::Matrix4d& truth = *frame->T_cam_marker_truth;
    if (hide >= 0) {
      const config::LayoutMarker& m = shown[static_cast<std::size_t>(hide)];
      Eigen::Matrix4d T_case_marker;
      for (int r = 0; r < 16; ++r) T_case_marker(r / 4, r % 4) = m.T_case_marker[r];
      std::vector<cv::Point> quad;
      const double h = 0.5 * m.size_mm + 0.25 * m.size_mm;  // the quiet zone too
      for (const auto& [x, y] : {std::pair{-h, h}, {h, h}, {h, -h}, {-h, -h}}) {
        const Eigen::Vector4d p = truth * T_case_marker * Eigen::Vector4d(x, y, 0, 1);
        const Eigen::Vector2d uv = sim_camera.project(p.head<3>());
        quad.emplace_back(static_cast<int>(uv.x()), static_cast<int>(uv.y()));
      }
      cv::fillConvexPoly(frame->gray, quad, cv::Scalar(180));
    }
    const TrackResult r = tracker.track(frame->gray, frame->t_capture_us);
    if (!r.detected) continue;
    ++e.detected;
    e.min_used = std::min(e.min_used, r.markers_used);
    const Eigen::Vector3d d = r.T_cam_marker.topRightCorner<3, 1>() - truth.topRightCorner<3, 1>();
    e.worst_translation_mm = std::max(e.worst_translation_mm, d.norm());
    const double rot = rotation_error_deg(r.T_cam_marker, truth);
    e.worst_rotation_deg = std::max(e.worst_rotation_deg, rot);
    e.mean_rotation_deg += rot;
  }
  if (e.detected > 0) e.mean_rotation_deg /= e.detected;
  return e;
}

// All four markers fit one pose, and the corners of all of them make it better than the
// case marker's alone: the rotation of a single 50 mm square at 400 mm is its weakest part.
TEST(MarkerTracker, ARigidLayoutUsesEveryMarkerAndBeatsOneMarker) {
  const std::vector<config::LayoutMarker> layout = four_marker_layout();
  const LayoutErrors all = track_layout(layout, layout);
  const LayoutErrors one = track_layout(layout, {layout[0]});
  RecordProperty("mean_rotation_deg_layout", std::to_string(all.mean_rotation_deg));
  RecordProperty("mean_rotation_deg_one", std::to_string(one.mean_rotation_deg));
  ASSERT_EQ(all.detected, all.frames);
  ASSERT_EQ(one.detected, one.frames);
  EXPECT_EQ(all.min_used, 4);
  EXPECT_EQ(one.min_used, 1);
  EXPECT_LT(all.worst_translation_mm, 1.0);
  EXPECT_LT(all.worst_rotation_deg, 0.3);
  EXPECT_LT(all.mean_rotation_deg, 0.5 * one.mean_rotation_deg);
}

// A hand over the case marker: the others carry the pose, in the same case frame.
TEST(MarkerTracker, ThePoseSurvivesAHiddenMarker) {
  const std::vector<config::LayoutMarker> layout = four_marker_layout();
  const LayoutErrors e = track_layout(layout, layout, /*hide=*/0);
  ASSERT_EQ(e.detected, e.frames);
  EXPECT_EQ(e.min_used, 3);
  EXPECT_LT(e.worst_translation_mm, 1.5);
  EXPECT_LT(e.worst_rotation_deg, 0.5);
}

// A marker that is not where the layout says (knocked off, or a typo in the case) must
// not pull the pose: its corners do not fit, and the pose comes from the largest marker.
TEST(MarkerTracker, AMarkerOffItsPlaceInTheLayoutIsLeftOut) {
  const std::vector<config::LayoutMarker> shown = four_marker_layout();
  std::vector<config::LayoutMarker> configured = shown;
  configured[2].T_case_marker = config::marker_from_object({80.0, -55.0, 0.0}, {0.0, 0.0, 0.0});
  const LayoutErrors e = track_layout(shown, configured);
  ASSERT_EQ(e.detected, e.frames);
  EXPECT_LT(e.min_used, 4);
  EXPECT_LT(e.worst_translation_mm, 1.5);
  EXPECT_LT(e.worst_rotation_deg, 1.0);
}

// Layout markers the tracker cannot use are refused by name.
TEST(MarkerTracker, ALayoutMarkerOutsideTheDictionaryIsRefused) {
  std::vector<config::LayoutMarker> layout = four_marker_layout();
  layout[1].id = 50;  // DICT_4X4_50 has 0..49
  try {
    MarkerTracker tracker(config::TrackingConfig{}, table1(), model::Distortion{}, {}, layout);
    FAIL() << "accepted marker 50";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("marker 50 (layout entry 2) is not in DICT_4X4_50"),
              std::string::npos)
        << e.what();
  }
}

// A cube with a marker on three faces, drawn by warping each marker's image onto where
// the face projects (independent of the simulator, which renders planar layouts only):
// a non-planar layout is solved as one rigid body.
TEST(MarkerTracker, ACubeOfMarkersIsSolvedAsOneBody) {
  const auto face = [](int id, const std::array<double, 3>& position,
                       const std::array<double, 3>& rotation) {
    config::LayoutMarker m;
    m.id = id;
    m.size_mm = 40.0;
    m.T_case_marker = config::marker_from_object(position, rotation);
    return m;
  };
  // A 60 mm cube about the case origin: front (+z), right (+x) and top (+y) faces.
  const std::vector<config::LayoutMarker> cube = {face(0, {0, 0, 30}, {0, 0, 0}),
                                                  face(1, {30, 0, 0}, {0, 90, 0}),
                                                  face(2, {0, 30, 0}, {-90, 0, 0})};
  // The cube 400 mm away, turned so that all three faces look at the camera.
  Eigen::Matrix4d truth = Eigen::Matrix4d::Identity();
  const Eigen::Matrix3d turn = (Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitX()) *
                                Eigen::AngleAxisd(-0.6, Eigen::Vector3d::UnitY()))
                                   .toRotationMatrix();
  truth.topLeftCorner<3, 3>() = Eigen::Vector3d(1, -1, -1).asDiagonal() * turn;
  truth.topRightCorner<3, 1>() << 5.0, -10.0, 400.0;
  const model::Intrinsics k = table1();

  // Drawn at 4× the resolution and reduced by pixel-area averaging, as a sensor integrates
  // light over its pixels; full-size pixel centre u is 4u + 1.5 there.
  constexpr int kSuper = 4;
  model::Intrinsics k_super = k;
  k_super.fx *= kSuper;
  k_super.fy *= kSuper;
  k_super.skew *= kSuper;
  k_super.cx = kSuper * k.cx + 0.5 * (kSuper - 1);
  k_super.cy = kSuper * k.cy + 0.5 * (kSuper - 1);
  cv::Mat super(480 * kSuper, 640 * kSuper, CV_8UC1, cv::Scalar(90));
  const cv::Ptr<cv::aruco::Dictionary> dictionary =
      cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50);
  int visible = 0;
  for (const config::LayoutMarker& m : cube) {
    Eigen::Matrix4d T_case_marker;
    for (int i = 0; i < 16; ++i) T_case_marker(i / 4, i % 4) = m.T_case_marker[i];
    const Eigen::Matrix4d T_cam_marker = truth * T_case_marker;
    if (T_cam_marker(2, 2) >= 0) continue;  // the face looks away from the camera
    ++visible;
    // The marker (6 cells of 12 px) inside a white quiet zone of one cell, on the face:
    // about the size it is drawn at, so that the warp's sampling does not alias.
    const int cell = 12, cells = 6, side = (cells + 2) * cell;
    cv::Mat marker, face_image(side, side, CV_8UC1, cv::Scalar(235));
    cv::aruco::drawMarker(dictionary, m.id, cells * cell, marker, 1);
    marker.copyTo(face_image(cv::Rect(cell, cell, cells * cell, cells * cell)));
    const double h = m.size_mm / 2 * (cells + 2) / cells;  // half-side of the white square
    std::vector<cv::Point2f> from, to;
    for (const auto& [x, y] : {std::pair{-h, h}, {h, h}, {h, -h}, {-h, -h}}) {
      const Eigen::Vector2d uv = model::project(k_super, T_cam_marker, Eigen::Vector3d(x, y, 0));
      to.emplace_back(static_cast<float>(uv.x()), static_cast<float>(uv.y()));
    }
    // Pixel centres are integers, so the image's outer corners are at −0.5 and side − 0.5.
    const float lo = -0.5f, hi = static_cast<float>(side) - 0.5f;
    from = {{lo, lo}, {hi, lo}, {hi, hi}, {lo, hi}};
    cv::warpPerspective(face_image, super, cv::getPerspectiveTransform(from, to), super.size(),
                        cv::INTER_LINEAR, cv::BORDER_TRANSPARENT);
  }
  cv::Mat image;
  cv::resize(super, image, cv::Size(640, 480), 0, 0, cv::INTER_AREA);
  ASSERT_EQ(visible, 3) << "the view must show all three faces";

  MarkerTracker tracker(config::TrackingConfig{}, k, model::Distortion{}, TrackerOptions{}, cube);
  const TrackResult r = tracker.track(image, 0);
  ASSERT_TRUE(r.detected);
  EXPECT_EQ(r.markers_used, 3);
  EXPECT_FALSE(r.ambiguous);
  const Eigen::Vector3d d = r.T_cam_marker.topRightCorner<3, 1>() - truth.topRightCorner<3, 1>();
  std::printf("cube of 3 markers: %.3f mm, %.3f deg from the truth, %.3f px RMS\n", d.norm(),
              rotation_error_deg(r.T_cam_marker, truth), r.reprojection_error_px);
  EXPECT_LT(d.norm(), 1.0);
  EXPECT_LT(rotation_error_deg(r.T_cam_marker, truth), 0.3);
  EXPECT_LT(r.reprojection_error_px, 0.3);
}

}  // namespace
}  // namespace ostd::tracking
