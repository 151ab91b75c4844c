// The guided recalibration's state machine on exact observations: targets, presses and
// socket requests, refused confirmations, the residual check, and what the display shows.
// The calibration store stands behind a recording sink here; the store itself is used in
// test_recalibration_e2e.cpp.
#include <cmath>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "daemon/common/error.hpp"
#include "daemon/recalibration/guided_spaam.hpp"
#include "tests/recalibration/wearer_model.hpp"

namespace ostd::recalibration {
namespace {

using controls::PressKind;

class RecordingSink : public CalibrationSink {
 public:
  std::string commit(const model::Calibration& calibration, double rms_px) override {
    if (refuse) throw Error("the folder is read-only");
    committed.push_back(calibration);
    committed_rms.push_back(rms_px);
    return "20260101T000000.000000Z-spaam-guided";
  }
  std::string keep_alignments(std::span<const model::SpaamCorrespondence> a) override {
    kept.emplace_back(a.begin(), a.end());
    return "/state/spaam-alignments.csv";
  }
  bool refuse = false;
  std::vector<model::Calibration> committed;
  std::vector<double> committed_rms;
  std::vector<std::vector<model::SpaamCorrespondence>> kept;
};

class GuidedSpaamTest : public ::testing::Test {
 protected:
  GuidedSpaam make(const config::RecalibrationConfig& cfg = {}) {
    return GuidedSpaam(cfg, 430, 240, sink, log);
  }
  // One frame: the wearer holds the head so that the marked point is seen `off_px` away
  // from the crosshair now shown, from the depth the guidance asks for.
  void aligned_frame(GuidedSpaam& g, const Eigen::Vector2d& off_px = Eigen::Vector2d::Zero()) {
    Observation o;
    o.t_capture_us = (t_us += 33'000);
    const Guidance shown = g.guidance();
    ASSERT_TRUE(shown.crosshair_px);
    const int index = g.progress().target - 1;
    o.T_cam_marker = wearer.head_pose(shown.crosshair_px->cast<double>() + off_px,
                                      index % 2 == 0 ? test::kNearMm : test::kFarMm);
    g.observe(o, base);
  }
  void lost_frame(GuidedSpaam& g) {
    Observation o;
    o.t_capture_us = (t_us += 33'000);
    o.problem = "the marker is not in view";
    g.observe(o, base);
  }

  RecordingSink sink;
  std::ostringstream log;
  test::Wearer wearer;
  // The calibration in force when a run starts (its display is 430×240).
  model::Calibration base = [] {
    model::Calibration c;
    c.camera = {520.7812, 520.6107, 330.9274, 237.5057, -0.1944};
    return c;
  }();
  int64_t t_us = 1'000'000;
};

TEST(Targets, TheDefaultIsAFourByTwoGridSnakingOverTheDisplay) {
  const std::vector<Eigen::Vector2i> t = target_pixels({}, 430, 240);
  const std::vector<Eigen::Vector2i> expected = {{54, 60},   {161, 60},  {269, 60},  {376, 60},
                                                 {376, 180}, {269, 180}, {161, 180}, {54, 180}};
  EXPECT_EQ(t, expected);
  config::RecalibrationConfig cfg;
  cfg.targets_px = {{{10, 10}}, {{20, 10}}, {{30, 10}}, {{10, 20}}, {{20, 20}}, {{30, 20}}};
  EXPECT_EQ(target_pixels(cfg, 430, 240).size(), 6u);
  EXPECT_EQ(target_pixels(cfg, 430, 240)[3], Eigen::Vector2i(10, 20));
  EXPECT_EQ(targets_problem(cfg, 430, 240), "");
  cfg.targets_px[4] = {{430, 20}};
  EXPECT_EQ(targets_problem(cfg, 430, 240),
            "recalibration.targets_px[4] = [430, 20] is outside the 430x240 display of the "
            "calibration (u 0 to 429, v 0 to 239)");
  RecordingSink sink;
  std::ostringstream log;
  EXPECT_THROW(GuidedSpaam(cfg, 430, 240, sink, log), Error);
}

TEST_F(GuidedSpaamTest, ALongPressStartsWithTheFirstCrosshairAndTheCaseHidden) {
  GuidedSpaam g = make();
  EXPECT_FALSE(g.guidance().crosshair_px);
  g.button(PressKind::kShort);  // idle: a short press is nothing
  lost_frame(g);
  EXPECT_EQ(g.progress().phase, Phase::kIdle);
  g.button(PressKind::kLong);
  EXPECT_EQ(g.progress().phase, Phase::kIdle) << "carried out at the next frame";
  lost_frame(g);
  const Progress p = g.progress();
  EXPECT_EQ(p.phase, Phase::kAligning);
  EXPECT_EQ(p.target, 1);
  EXPECT_EQ(p.targets, 8);
  const Guidance shown = g.guidance();
  ASSERT_TRUE(shown.crosshair_px);
  EXPECT_EQ(*shown.crosshair_px, Eigen::Vector2i(54, 60));
  EXPECT_TRUE(shown.hide_case);
  EXPECT_TRUE(shown.message_at_bottom) << "the crosshair is in the top half";
  EXPECT_EQ(shown.message.substr(0, shown.message.find('\n')), "RECALIBRATION  1 of 8");
  EXPECT_NE(log.str().find("ostd: recalibration started by the button (long press): 8 targets"),
            std::string::npos)
      << log.str();
}

TEST_F(GuidedSpaamTest, AConfirmationWithoutAPoseIsRefusedForThatTarget) {
  GuidedSpaam g = make();
  g.button(PressKind::kLong);
  lost_frame(g);
  g.button(PressKind::kShort);
  lost_frame(g);
  Progress p = g.progress();
  EXPECT_EQ(p.target, 1) << "not taken";
  EXPECT_EQ(p.refused, 1);
  EXPECT_NE(g.guidance().message.find("NOT TAKEN: the marker is not in view"), std::string::npos)
      << g.guidance().message;
  EXPECT_NE(log.str().find("confirmation of target 1 of 8 by the button (short press) refused: "
                           "the marker is not in view"),
            std::string::npos)
      << log.str();
  EXPECT_TRUE(g.alignments().empty());
  // Aligned and pressed again: taken, and the note is gone.
  g.button(PressKind::kShort);
  aligned_frame(g);
  p = g.progress();
  EXPECT_EQ(p.target, 2);
  EXPECT_EQ(g.alignments().size(), 1u);
  EXPECT_EQ(g.guidance().message.find("NOT TAKEN"), std::string::npos);
  EXPECT_EQ(*g.guidance().crosshair_px, Eigen::Vector2i(161, 60));
}

TEST_F(GuidedSpaamTest, ExactAlignmentsGiveTheTrueProjectionAndItIsCommitted) {
  GuidedSpaam g = make();
  ASSERT_TRUE(g.request_start("the control socket").ok);
  lost_frame(g);
  for (int k = 0; k < 8; ++k) {
    aligned_frame(g);  // the head comes to rest
    ASSERT_TRUE(g.request_confirm("the control socket").ok) << k;
    aligned_frame(g);
  }
  ASSERT_EQ(sink.committed.size(), 1u) << log.str();
  const model::Calibration& c = sink.committed[0];
  ASSERT_TRUE(c.P_display_cam);
  EXPECT_LT(test::max_reprojection_difference_px(*c.P_display_cam, wearer.P_display_cam()), 1e-6);
  EXPECT_LT(sink.committed_rms[0], 1e-6);
  EXPECT_EQ(c.camera.fx, base.camera.fx) << "the rest is the base's";
  EXPECT_EQ(c.display_width, 430);
  ASSERT_EQ(sink.kept.size(), 1u);
  EXPECT_EQ(sink.kept[0].size(), 8u);
  const Progress p = g.progress();
  EXPECT_EQ(p.phase, Phase::kIdle);
  EXPECT_EQ(p.last.rfind("accepted: RMS 0.00 px", 0), 0u) << p.last;
  EXPECT_NE(p.last.find("stored as 20260101T000000.000000Z-spaam-guided"), std::string::npos);
  const Guidance shown = g.guidance();
  EXPECT_FALSE(shown.crosshair_px);
  EXPECT_FALSE(shown.hide_case);
  EXPECT_EQ(shown.message.substr(0, 12), "RECALIBRATED");
  // The result stays for kResultShownUs of capture time, then the display is clear.
  t_us += kResultShownUs;
  lost_frame(g);
  EXPECT_EQ(g.guidance().message, "");
}

TEST_F(GuidedSpaamTest, AlignmentsWorseThanTheThresholdAreDiscarded) {
  config::RecalibrationConfig cfg;
  cfg.max_rms_px = 2.5;
  GuidedSpaam g = make(cfg);
  g.button(PressKind::kLong);
  lost_frame(g);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 8.0);
  for (int k = 0; k < 8; ++k) {
    g.button(PressKind::kShort);
    aligned_frame(g, Eigen::Vector2d(noise(rng), noise(rng)));
  }
  EXPECT_TRUE(sink.committed.empty()) << "nothing stored";
  ASSERT_EQ(sink.kept.size(), 1u) << "the alignments are kept all the same";
  const Progress p = g.progress();
  EXPECT_EQ(p.phase, Phase::kIdle);
  EXPECT_EQ(p.last.rfind("discarded: RMS ", 0), 0u) << p.last;
  EXPECT_NE(p.last.find("is above recalibration.max_rms_px 2.50 px; keeping the calibration in "
                        "force (the alignments are in /state/spaam-alignments.csv)"),
            std::string::npos)
      << p.last;
  EXPECT_EQ(g.guidance().message.rfind("RECALIBRATION DISCARDED\nRMS ", 0), 0u)
      << g.guidance().message;
  EXPECT_NE(g.guidance().message.find("the old calibration stays"), std::string::npos);
}

TEST_F(GuidedSpaamTest, AlignmentsAllFromOneHeadPositionGiveTheSolversReason) {
  GuidedSpaam g = make();
  g.button(PressKind::kLong);
  lost_frame(g);
  const Eigen::Matrix4d still = wearer.head_pose(Eigen::Vector2d(215, 120), test::kNearMm);
  for (int k = 0; k < 8; ++k) {
    g.button(PressKind::kShort);
    Observation o;
    o.t_capture_us = (t_us += 33'000);
    o.T_cam_marker = still;
    g.observe(o, base);
  }
  EXPECT_TRUE(sink.committed.empty());
  const std::string last = g.progress().last;
  EXPECT_NE(last.find("discarded: SPAAM: all 8 points lie at nearly one depth"), std::string::npos)
      << last;
  // On the display the reason is broken into lines that fit.
  const std::string shown = g.guidance().message;
  EXPECT_EQ(shown.rfind("RECALIBRATION DISCARDED\nSPAAM: all 8 points lie at nearly", 0), 0u)
      << shown;
  std::size_t start = 0;
  while (start < shown.size()) {
    std::size_t end = shown.find('\n', start);
    if (end == std::string::npos) end = shown.size();
    EXPECT_LE(end - start, 42u) << shown.substr(start, end - start);
    start = end + 1;
  }
}

TEST_F(GuidedSpaamTest, ALongPressCancelsAndNothingIsStored) {
  GuidedSpaam g = make();
  g.button(PressKind::kLong);
  lost_frame(g);
  for (int k = 0; k < 3; ++k) {
    g.button(PressKind::kShort);
    aligned_frame(g);
  }
  EXPECT_EQ(g.progress().target, 4);
  g.button(PressKind::kLong);
  lost_frame(g);
  const Progress p = g.progress();
  EXPECT_EQ(p.phase, Phase::kIdle);
  EXPECT_EQ(p.last, "cancelled by the button (long press) at target 4 of 8");
  EXPECT_TRUE(sink.committed.empty());
  EXPECT_TRUE(sink.kept.empty()) << "an unfinished run is not kept";
  EXPECT_EQ(g.guidance().message.rfind("RECALIBRATION CANCELLED", 0), 0u);
  EXPECT_FALSE(g.guidance().crosshair_px);
  // A new start begins at target 1 again, with no alignments of the old run.
  g.button(PressKind::kLong);
  lost_frame(g);
  EXPECT_EQ(g.progress().target, 1);
  EXPECT_TRUE(g.alignments().empty());
}

TEST_F(GuidedSpaamTest, SocketRequestsThatCannotApplyAreRefusedWithWhatToDo) {
  GuidedSpaam g = make();
  Reply r = g.request_confirm("the control socket");
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("no recalibration is running"), std::string::npos);
  EXPECT_FALSE(g.request_cancel("the control socket").ok);
  EXPECT_TRUE(g.request_start("the control socket").ok);
  r = g.request_start("the control socket");
  EXPECT_FALSE(r.ok) << "queued, not yet carried out, but already running";
  EXPECT_NE(r.message.find("already running"), std::string::npos);
  EXPECT_TRUE(g.request_confirm("the control socket").ok) << "after the queued start";
  lost_frame(g);
  EXPECT_EQ(g.progress().refused, 1) << "the confirm came with a frame without a pose";
  EXPECT_TRUE(g.request_cancel("the control socket").ok);
  lost_frame(g);
  EXPECT_EQ(g.progress().last, "cancelled by the control socket at target 1 of 8");
}

TEST_F(GuidedSpaamTest, AStoreThatRefusesLeavesTheRunDiscarded) {
  sink.refuse = true;
  GuidedSpaam g = make();
  g.button(PressKind::kLong);
  lost_frame(g);
  for (int k = 0; k < 8; ++k) {
    g.button(PressKind::kShort);
    aligned_frame(g);
  }
  EXPECT_EQ(g.progress().last.rfind("discarded: the calibration store refused it: the folder is "
                                    "read-only",
                                    0),
            0u)
      << g.progress().last;
}

TEST_F(GuidedSpaamTest, TheMessageStaysOffTheCrosshair) {
  GuidedSpaam g = make();
  g.button(PressKind::kLong);
  lost_frame(g);
  for (int k = 0; k < 4; ++k) {
    EXPECT_TRUE(g.guidance().message_at_bottom) << "target " << k + 1 << " is in the top row";
    g.button(PressKind::kShort);
    aligned_frame(g);
  }
  EXPECT_EQ(*g.guidance().crosshair_px, Eigen::Vector2i(376, 180));
  EXPECT_FALSE(g.guidance().message_at_bottom);
  EXPECT_NE(g.guidance().message.find("from closer"), std::string::npos) << "target 5 is near";
}

}  // namespace
}  // namespace ostd::recalibration
