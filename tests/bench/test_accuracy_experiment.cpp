// The paper's section 5.4 experiment on its reduced set (what `ostd bench accuracy
// --quick` runs): it produces its table and its Fig. 8 plot, the tracker meets accuracy
// bounds measured on it, and the chosen corner refinement is better than none.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <sstream>

#include <opencv2/imgcodecs.hpp>

#include "daemon/bench/accuracy_experiment.hpp"
#include "daemon/calibration/calibration_file.hpp"
#include "daemon/config/config_parser.hpp"

namespace ostd::bench {
namespace {

ExperimentOptions quick_experiment() {
  const std::filesystem::path file = std::filesystem::path(OSTD_SOURCE_DIR) / "config/ostd.toml";
  const config::Parsed<config::Config> parsed = config::parse_config_file(file);
  if (!parsed.value) throw std::runtime_error("config/ostd.toml does not parse");
  ExperimentOptions o = default_experiment(
      *parsed.value, calibration::load_calibration(parsed.value->calibration_file), true);
  // ctest runs each test in its own process, so each pays for the experiment: one frame
  // per table position (17 positions) and 10 still frames keep that to seconds.
  o.frames_per_step = 1;
  o.jitter_frames = 10;
  return o;
}

const ConditionResult& row(const std::vector<ConditionResult>& rows, const std::string& camera,
                           const std::string& condition) {
  for (const ConditionResult& r : rows) {
    if (r.camera == camera && r.condition == condition) return r;
  }
  throw std::runtime_error("no row " + camera + " " + condition);
}

// One run of the reduced experiment serves every test of the suite in a process.
class AccuracyExperiment : public testing::Test {
 protected:
  static void SetUpTestSuite() {
    options_ = new ExperimentOptions(quick_experiment());
    rows_ = new std::vector<ConditionResult>(run_accuracy_experiment(*options_));
  }
  static void TearDownTestSuite() {
    delete rows_;
    delete options_;
  }
  static ExperimentOptions* options_;
  static std::vector<ConditionResult>* rows_;
};
ExperimentOptions* AccuracyExperiment::options_ = nullptr;
std::vector<ConditionResult>* AccuracyExperiment::rows_ = nullptr;

TEST_F(AccuracyExperiment, PrintsOneTableRowPerCameraAndConditionAndWritesTheFig8Plot) {
  ASSERT_EQ(rows_->size(), options_->cameras.size() * options_->conditions.size());
  std::ostringstream table;
  print_accuracy_table(table, *options_, *rows_);
  for (const CameraSetup& c : options_->cameras) {
    for (const ImageCondition& k : options_->conditions) {
      EXPECT_NE(table.str().find(c.name + std::string(9 - c.name.size(), ' ') + " " + k.name),
                std::string::npos)
          << c.name << " " << k.name << "\n"
          << table.str();
    }
  }
  const std::filesystem::path png =
      std::filesystem::temp_directory_path() / "ostd-test-accuracy-fig8.png";
  std::filesystem::remove(png);
  write_fig8_plot(png, *rows_, "noise");
  const cv::Mat image = cv::imread(png.string());
  ASSERT_FALSE(image.empty());
  // Two panels (x, y) per camera.
  EXPECT_EQ(image.cols, 2 * 620);
  EXPECT_EQ(image.rows, 40 + 380 * static_cast<int>(options_->cameras.size()));
  std::filesystem::remove(png);
}

// Every frame of every condition finds the marker: the conditions are ones a webcam
// has, not ones that defeat detection.
TEST_F(AccuracyExperiment, TheMarkerIsFoundInEveryFrameOfEveryCondition) {
  for (const ConditionResult& r : *rows_) {
    EXPECT_EQ(r.detected, r.frames) << r.camera << " " << r.condition;
    EXPECT_EQ(r.jitter_detected, options_->jitter_frames) << r.camera << " " << r.condition;
  }
}

// Bounds on 640×480 (the paper's camera), 2–3× what the quick set measured (seeded, so
// repeatable): clean lateral max 0.033 mm, depth max 0.16 mm, rotation max 0.11°,
// registration p95 0.055 mm; noise (σ 2, blur 0.6 px) lateral p95 0.027 mm, depth p95
// 0.13 mm, rotation p95 0.20°, registration p95 0.051 mm, jitter 0.030 mm. The margin
// absorbs another OpenCV build's detector; a wrong corner refinement or a corner bias of
// 0.1 px (≈ 0.6 mm of depth) does not fit under them.
TEST_F(AccuracyExperiment, ThePaperCameraMeetsMeasuredBoundsOnCleanAndNoisyFrames) {
  const ConditionResult& clean = row(*rows_, "640x480", "clean");
  EXPECT_LT(clean.lateral_mm.max, 0.1);
  EXPECT_LT(clean.depth_mm.max, 0.4);
  EXPECT_LT(clean.rotation_deg.max, 0.3);
  EXPECT_LT(clean.registration_mm.p95, 0.15);
  const ConditionResult& noise = row(*rows_, "640x480", "noise");
  EXPECT_LT(noise.lateral_mm.p95, 0.1);
  EXPECT_LT(noise.depth_mm.p95, 0.4);
  EXPECT_LT(noise.rotation_deg.p95, 0.4);
  EXPECT_LT(noise.registration_mm.p95, 0.15);
  EXPECT_LT(noise.jitter_mm, 0.08);
}

// The pose filter on the still marker of the default webcam condition: once settled, it
// leaves at most ~40 % of the raw jitter (a 1 Hz low-pass on 30 fps white noise leaves
// ~31 %; tests/tracking/test_pose_filter.cpp has the filter's own bounds).
TEST(PoseFilterOnTheExperiment, TheFilterCutsTheStillMarkersJitter) {
  ExperimentOptions o = quick_experiment();
  o.cameras.resize(1);
  o.conditions.erase(std::remove_if(o.conditions.begin(), o.conditions.end(),
                                    [](const ImageCondition& c) { return c.name != "noise"; }),
                     o.conditions.end());
  ASSERT_EQ(o.conditions.size(), 1u);
  o.jitter_frames = 90;
  const std::vector<ConditionResult> rows = run_accuracy_experiment(o);
  ASSERT_EQ(rows.size(), 1u);
  const ConditionResult& r = rows.front();
  ASSERT_EQ(r.jitter_detected, o.jitter_frames);
  EXPECT_GT(r.jitter_mm, 0.005) << "no noise to filter: the test proves nothing";
  EXPECT_LT(r.jitter_filtered_mm, 0.5 * r.jitter_mm);
  RecordProperty("jitter_raw_mm", std::to_string(r.jitter_mm));
  RecordProperty("jitter_filtered_mm", std::to_string(r.jitter_filtered_mm));
}

// The example case's four-marker board against its one marker, on the condition where one
// marker misses the rotation goal (strong noise): the board's corners pin the tilt down.
TEST(MarkerBoardOnTheExperiment, TheBoardMeetsTheRotationGoalWhereOneMarkerMissesIt) {
  ExperimentOptions o = quick_experiment();
  o.cameras.resize(1);
  o.conditions.erase(std::remove_if(o.conditions.begin(), o.conditions.end(),
                                    [](const ImageCondition& c) { return c.name != "noise-x3"; }),
                     o.conditions.end());
  ASSERT_EQ(o.conditions.size(), 1u);
  const std::vector<ConditionResult> one = run_accuracy_experiment(o);
  const config::Parsed<config::Case> board = config::parse_case_file(
      std::filesystem::path(OSTD_SOURCE_DIR) / "config/cases/example/board.toml",
      o.tracking.dictionary);
  ASSERT_TRUE(board.value.has_value());
  ASSERT_EQ(board.value->markers.size(), 4u);
  o.layout = board.value->markers;
  const std::vector<ConditionResult> four = run_accuracy_experiment(o);
  ASSERT_EQ(one.size(), 1u);
  ASSERT_EQ(four.size(), 1u);
  EXPECT_EQ(four[0].detected, four[0].frames);
  RecordProperty("rotation_p95_one", std::to_string(one[0].rotation_deg.p95));
  RecordProperty("rotation_p95_board", std::to_string(four[0].rotation_deg.p95));
  EXPECT_LT(four[0].rotation_deg.p95, 0.3);
  EXPECT_LT(four[0].rotation_deg.p95, 0.5 * one[0].rotation_deg.p95);
  EXPECT_LT(four[0].registration_mm.p95, one[0].registration_mm.p95);
}

// The "pick with data" evidence: on the clean condition the chosen refinement gives a
// smaller depth error than ArUco's unrefined corners and than OpenCV's SUBPIX as
// configured by default, because its corners are not pulled inwards.
TEST(CornerRefinement, TheChosenRefinementBeatsNoneAndDefaultSubpixInDepthOnCleanFrames) {
  ExperimentOptions o = quick_experiment();
  o.cameras.resize(1);
  std::vector<RefinementResult> results = compare_refinements(o, {"clean"});
  const auto depth_of = [&](const std::string& method) {
    for (const RefinementResult& r : results) {
      if (r.method == method) return r.rows.at(0).depth_mm.mean;
    }
    throw std::runtime_error("no method " + method);
  };
  const double chosen =
      depth_of(std::string(tracking::to_string(tracking::TrackerOptions{}.refinement)));
  EXPECT_LT(chosen, depth_of("none"));
  EXPECT_LT(chosen, depth_of("subpix w5 acc0.1 (OpenCV)"));
  RecordProperty("depth_mean_mm_chosen", std::to_string(chosen));
  RecordProperty("depth_mean_mm_none", std::to_string(depth_of("none")));
}

}  // namespace
}  // namespace ostd::bench
