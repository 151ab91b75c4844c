// The guidance's figures against geometry computed by hand: the drill on the planned
// axis, tilted by a known angle, at known depths; the nerve distance against analytic
// surfaces (a plane, a cylinder made here, not by the case generator) and the example
// case's canal; the alarm's rule at the margin; the final hole of a scripted drilling.
#include <cmath>
#include <filesystem>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "daemon/common/error.hpp"
#include "daemon/config/case_parser.hpp"
#include "daemon/guidance/guidance.hpp"
#include "overlay/mesh.hpp"

namespace ostd::guidance {
namespace {

namespace fs = std::filesystem;
using Eigen::Vector3d;
using Eigen::Vector3f;

constexpr double kPi = std::numbers::pi;

double radians(double degrees) {
  return degrees * kPi / 180.0;
}

// The example case's plan: straight down the case's z from 20.5 to 10.5.
config::CasePlan vertical_plan() {
  config::CasePlan plan;
  plan.entry_mm = {17.011, -45.171, 20.5};
  plan.apex_mm = {17.011, -45.171, 10.5};
  plan.diameter_mm = 4;
  plan.length_mm = 10;
  return plan;
}

Vector3d entry_of(const config::CasePlan& p) {
  return {p.entry_mm[0], p.entry_mm[1], p.entry_mm[2]};
}

struct TriangleMesh {
  std::vector<Vector3f> positions;
  std::vector<uint32_t> indices;
  NerveSurface surface(const Eigen::Matrix4d& T = Eigen::Matrix4d::Identity()) const {
    return NerveSurface(positions, indices, T);
  }
};

// A square of side 2·half in the plane z = height, two triangles.
TriangleMesh flat_square(double half, double height) {
  const auto h = static_cast<float>(half), z = static_cast<float>(height);
  return {{{-h, -h, z}, {h, -h, z}, {h, h, z}, {-h, h, z}}, {0, 1, 2, 0, 2, 3}};
}

// A closed cylinder about the x axis, radius r, from x = -half to half, `sides` vertices
// around (the first at angle 0, i.e. on +y), capped at both ends.
TriangleMesh cylinder(double r, double half, int sides) {
  TriangleMesh m;
  for (const double x : {-half, half}) {
    for (int i = 0; i < sides; ++i) {
      const double phi = 2 * kPi * i / sides;
      m.positions.emplace_back(Vector3d(x, r * std::cos(phi), r * std::sin(phi)).cast<float>());
    }
  }
  const auto n = static_cast<uint32_t>(sides);
  for (uint32_t i = 0; i < n; ++i) {
    const uint32_t j = (i + 1) % n;
    m.indices.insert(m.indices.end(), {i, n + i, j, j, n + i, n + j});
  }
  for (const double x : {-half, half}) {
    const auto centre = static_cast<uint32_t>(m.positions.size());
    m.positions.emplace_back(static_cast<float>(x), 0.0f, 0.0f);
    const uint32_t ring = x < 0 ? 0 : n;
    for (uint32_t i = 0; i < n; ++i)
      m.indices.insert(m.indices.end(), {centre, ring + i, ring + (i + 1) % n});
  }
  return m;
}

// ---- the live figures ----------------------------------------------------------------

TEST(Figures, TipOnTheAxisAlignedWithThePlan) {
  const config::CasePlan plan = vertical_plan();
  const NerveSurface far_away = flat_square(5, -100).surface();
  for (const double depth : {-3.0, 0.0, 4.0, 10.0, 11.5}) {
    SCOPED_TRACE(depth);
    const Figures f = compute_figures(plan, far_away,
                                      {entry_of(plan) - Vector3d(0, 0, depth), -Vector3d::UnitZ()});
    EXPECT_NEAR(f.entry_offset_mm, 0, 1e-12);
    EXPECT_NEAR(f.angle_deg, 0, 1e-12);
    EXPECT_NEAR(f.tilt.norm(), 0, 1e-12);
    EXPECT_NEAR(f.depth_mm, depth, 1e-12);
    EXPECT_NEAR(f.depth_remaining_mm, 10 - depth, 1e-12) << "negative past the apex";
  }
}

TEST(Figures, OffsetAndTiltAreMeasuredPerpendicularToTheAxis) {
  const config::CasePlan plan = vertical_plan();
  const NerveSurface far_away = flat_square(5, -100).surface();
  // 1.5 mm toward +x and 2 mm toward −y of the axis, 3 mm deep; the bur leaning 5°
  // toward +y (its tip ahead of the handpiece in −z).
  const Vector3d tip = entry_of(plan) + Vector3d(1.5, -2, -3);
  const Vector3d direction(0, std::sin(radians(5)), -std::cos(radians(5)));
  const Figures f = compute_figures(plan, far_away, {tip, 7 * direction});  // any length
  EXPECT_NEAR(f.entry_offset_mm, 2.5, 1e-12);
  EXPECT_NEAR((f.lateral_offset_mm - Vector3d(1.5, -2, 0)).norm(), 0, 1e-12);
  EXPECT_NEAR(f.angle_deg, 5, 1e-9);
  EXPECT_NEAR((f.tilt - Vector3d(0, std::sin(radians(5)), 0)).norm(), 0, 1e-12);
  EXPECT_NEAR(f.depth_mm, 3, 1e-12);
  EXPECT_NEAR(f.depth_remaining_mm, 7, 1e-12);

  // Before the drill enters: the same offset, above the entry plane.
  const Figures above =
      compute_figures(plan, far_away, {entry_of(plan) + Vector3d(1, 0, 4), direction});
  EXPECT_NEAR(above.entry_offset_mm, 1, 1e-12);
  EXPECT_NEAR(above.depth_mm, -4, 1e-12);
  EXPECT_NEAR(above.depth_remaining_mm, 14, 1e-12);

  // A plan along no axis of the frame, a drill turned 5° about a perpendicular to it.
  config::CasePlan oblique = plan;
  oblique.apex_mm = {plan.entry_mm[0] + 6, plan.entry_mm[1] - 2, plan.entry_mm[2] - 8};
  const Vector3d a = Vector3d(6, -2, -8).normalized();
  const Vector3d perpendicular = a.cross(Vector3d(0.3, 0.9, 0.1)).normalized();
  const Vector3d turned = Eigen::AngleAxisd(radians(5), perpendicular) * a;
  const Figures g = compute_figures(oblique, far_away, {entry_of(plan) + 4 * a, turned});
  EXPECT_NEAR(g.angle_deg, 5, 1e-9);
  EXPECT_NEAR(g.entry_offset_mm, 0, 1e-12);
  EXPECT_NEAR(g.depth_remaining_mm, std::sqrt(104.0) - 4, 1e-12);
  // Backwards is 180°, not 0.
  EXPECT_NEAR(compute_figures(oblique, far_away, {entry_of(plan), -a}).angle_deg, 180, 1e-9);
}

// ---- the nerve's distance ------------------------------------------------------------

TEST(NerveDistance, ToAPlaneIsTheHeightAboveIt) {
  const NerveSurface plane = flat_square(20, 3).surface();
  EXPECT_EQ(plane.triangle_count(), 2u);
  for (const double z : {3.5, 5.0, 12.25}) {
    const NerveSurface::Nearest n = plane.nearest({1, -2, z});
    EXPECT_NEAR(n.distance_mm, z - 3, 1e-6);
    EXPECT_NEAR((n.point_mm - Vector3d(1, -2, 3)).norm(), 0, 1e-6);
  }
  // Beyond its edge: to the edge.
  EXPECT_NEAR(plane.nearest({23, 0, 7}).distance_mm, 5, 1e-6);
}

TEST(NerveDistance, ToACylinderMatchesTheAnalyticDistance) {
  // A 2.5 mm canal as a 64-sided tube: its facets lie at most r (1 − cos(π/64)) = 1.5 µm
  // inside the true cylinder, so the mesh distance is within 2 µm of the analytic one.
  constexpr double kRadius = 1.25;
  const TriangleMesh tube = cylinder(kRadius, 30, 64);
  // Placed like a case object: turned and moved; the distance is taken in the case frame.
  Eigen::Affine3d T = Eigen::Translation3d(10, -40, 7) * Eigen::AngleAxisd(0.4, Vector3d::UnitZ());
  const NerveSurface nerve = tube.surface(T.matrix());
  std::mt19937 random(7);
  std::uniform_real_distribution<double> along(-25, 25), angle(0, 2 * kPi), radius(0, 6);
  for (int i = 0; i < 200; ++i) {
    const double x = along(random), phi = angle(random), r = radius(random);
    const Vector3d local(x, r * std::cos(phi), r * std::sin(phi));
    const double analytic = r - kRadius;  // negative inside
    const NerveSurface::Nearest n = nerve.nearest(T * local);
    ASSERT_NEAR(n.distance_mm, analytic, 2e-3) << "at " << local.transpose();
    // The nearest point is on the cylinder, radially out from the axis.
    const Vector3d q = T.inverse() * n.point_mm;
    ASSERT_NEAR(std::hypot(q.y(), q.z()), kRadius, 2e-3);
  }
  // Past the end caps: to the cap.
  EXPECT_NEAR(nerve.nearest(T * Vector3d(33, 0.5, 0)).distance_mm, 3, 1e-6);
}

TEST(NerveDistance, TheExampleApexIsTwoMillimetresAboveTheCanal) {
  // make_example_case puts the implant's apex 2.0 mm above the canal's roof (kNerveGap);
  // the plan's apex is the implant's, and the canal's mesh is placed by the case.
  const fs::path case_file = fs::path(OSTD_SOURCE_DIR) / "config/cases/example/case.toml";
  const config::Parsed<config::Case> parsed = config::parse_case_file(case_file);
  ASSERT_TRUE(parsed.value && parsed.value->plan);
  const config::Case& c = *parsed.value;
  const config::CaseObject* canal = nullptr;
  for (const auto& o : c.objects)
    if (o.name == c.plan->nerve_object) canal = &o;
  ASSERT_NE(canal, nullptr);
  const overlay::Mesh mesh = overlay::load_mesh(canal->mesh);
  const Eigen::Matrix4d T =
      Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(canal->T_marker_object.data());
  const NerveSurface nerve(mesh.positions, mesh.indices, T);
  const Vector3d apex(c.plan->apex_mm[0], c.plan->apex_mm[1], c.plan->apex_mm[2]);
  const NerveSurface::Nearest n = nerve.nearest(apex);
  EXPECT_NEAR(n.distance_mm, 2.0, 0.05);
  EXPECT_LT(n.point_mm.z(), apex.z()) << "the canal is below the apex";
  // At the entry the canal is 12 mm down; inside it the distance is negative.
  EXPECT_NEAR(nerve.nearest(entry_of(*c.plan)).distance_mm, 12.0, 0.05);
  EXPECT_LT(nerve.nearest(apex - Vector3d(0, 0, 3.25)).distance_mm, -1.0) << "the canal's centre";
}

TEST(NerveDistance, AMeshWithoutTrianglesIsRefused) {
  const std::vector<Vector3f> points = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  EXPECT_THROW(NerveSurface(points, std::vector<uint32_t>{}), Error);
  EXPECT_THROW(NerveSurface(points, std::vector<uint32_t>{0, 1, 3}), Error);
}

// ---- the band and the alarm ----------------------------------------------------------

TEST(Band, RedInsideTheMarginAmberWithinTwiceItGreenBeyond) {
  EXPECT_EQ(band_for(1.999, 2), Band::kRed);
  EXPECT_EQ(band_for(-0.5, 2), Band::kRed);
  EXPECT_EQ(band_for(2.0, 2), Band::kAmber);
  EXPECT_EQ(band_for(3.999, 2), Band::kAmber);
  EXPECT_EQ(band_for(4.0, 2), Band::kGreen);
  EXPECT_EQ(band_for(std::nan(""), 2), Band::kRed);
  EXPECT_STREQ(to_string(Band::kAmber), "amber");
}

TEST(NerveAlarm, FiresExactlyWhenTheTipCrossesTheMarginAndClearsWhenItLeaves) {
  config::CasePlan plan = vertical_plan();
  plan.safety_margin_mm = 2.0;
  // The nerve a plane 0 mm high, the tip coming down onto it and going back: the
  // distance is the tip's height, exactly.
  const NerveSurface nerve = flat_square(100, 0).surface();
  const Vector3d xy(17, -45, 0);
  NerveAlarm alarm;
  auto at = [&](double height) {
    return alarm.observe(
        compute_figures(plan, nerve, {xy + Vector3d(0, 0, height), -Vector3d::UnitZ()}));
  };
  EXPECT_EQ(at(2.5), NerveAlarm::Change::kNone);
  EXPECT_EQ(at(2.0), NerveAlarm::Change::kNone) << "at the margin itself: not closer than it";
  EXPECT_FALSE(alarm.active());
  EXPECT_EQ(at(1.9999), NerveAlarm::Change::kFired);
  EXPECT_TRUE(alarm.active());
  EXPECT_EQ(at(1.0), NerveAlarm::Change::kNone);
  EXPECT_EQ(at(1.9999), NerveAlarm::Change::kNone);
  EXPECT_EQ(at(2.0), NerveAlarm::Change::kCleared) << "no hysteresis";
  EXPECT_FALSE(alarm.active());

  // Down in 0.05 mm steps from 4 mm and back: on for exactly the samples below 2 mm.
  std::vector<double> heights;
  for (int i = 80; i >= 0; --i) heights.push_back(0.05 * i);
  for (int i = 1; i <= 80; ++i) heights.push_back(0.05 * i);
  int fired = 0, cleared = 0;
  for (const double h : heights) {
    const NerveAlarm::Change change = at(h);
    fired += change == NerveAlarm::Change::kFired;
    cleared += change == NerveAlarm::Change::kCleared;
    ASSERT_EQ(alarm.active(), h < 2.0) << "at " << h << " mm";
    if (change == NerveAlarm::Change::kFired) {
      EXPECT_NEAR(h, 1.95, 1e-9);
    }
    if (change == NerveAlarm::Change::kCleared) {
      EXPECT_NEAR(h, 2.0, 1e-9);
    }
  }
  EXPECT_EQ(fired, 1);
  EXPECT_EQ(cleared, 1);
}

// ---- the final hole ------------------------------------------------------------------

// A scripted drilling: the handpiece comes down from 5 mm above the entry plane along a
// line that starts `offset` beside the entry (toward +x), leans `tilt_deg` (toward +x
// too), and goes `too_deep` past the planned depth, pecking (in 3 mm, out 1.5 mm) on
// the way, then out; each position disturbed by `noise` mm (uniform, per coordinate).
std::vector<Vector3d> scripted_drilling(const config::CasePlan& plan, double offset,
                                        double tilt_deg, double too_deep, double noise) {
  const Vector3d a(0, 0, -1);
  const Vector3d h(std::sin(radians(tilt_deg)), 0, -std::cos(radians(tilt_deg)));
  const Vector3d start = entry_of(plan) + Vector3d(offset, 0, 0);
  const double length = (10 + too_deep) / h.dot(a);  // along the hole, to that depth
  std::vector<double> along;
  for (double s = -5; s < 0; s += 0.25) along.push_back(s);
  for (double reached = 0; reached < length;) {
    const double next = std::min(length, reached + 3);
    for (double s = reached; s < next; s += 0.1) along.push_back(s);
    for (double s = next; s > next - 1.5; s -= 0.1) along.push_back(s);
    reached = next;
  }
  for (double s = length; s > -5; s -= 0.2) along.push_back(s);
  std::mt19937 random(13);
  std::uniform_real_distribution<double> jitter(-noise, noise);
  std::vector<Vector3d> tips;
  tips.reserve(along.size());
  for (const double s : along) {
    tips.push_back(start + s * h + Vector3d(jitter(random), jitter(random), jitter(random)));
  }
  return tips;
}

TEST(FinalHole, RecoversTheScriptedEntryOffsetTiltAndDepth) {
  const config::CasePlan plan = vertical_plan();
  // Exactly, without noise: offset 1 mm, 5° tilt, 0.5 mm too deep.
  const std::vector<Vector3d> tips = scripted_drilling(plan, 1.0, 5.0, 0.5, 0.0);
  std::string why;
  const std::optional<Hole> hole = find_hole(plan, tips, &why);
  ASSERT_TRUE(hole) << why;
  const Deviation d = deviation_of(plan, *hole);
  EXPECT_NEAR(d.entry_mm, 1.0, 1e-9);
  EXPECT_NEAR(d.angle_deg, 5.0, 1e-9);
  EXPECT_NEAR(d.depth_error_mm, 0.5, 1e-9);
  // The apex: 1 mm off at the entry plus 10.5 mm of depth leaning 5°.
  const double lateral = 1.0 + 10.5 * std::tan(radians(5));
  EXPECT_NEAR(d.apex_lateral_mm, lateral, 1e-9);
  EXPECT_NEAR(d.apex_mm, std::hypot(lateral, 0.5), 1e-9);
  EXPECT_NEAR(hole->rms_from_axis_mm, 0, 1e-9);

  // With the tracking's noise, ±0.1 mm a coordinate: within 0.1 mm and 0.5°.
  const std::optional<Hole> noisy = find_hole(plan, scripted_drilling(plan, 1.0, 5.0, 0.5, 0.1));
  ASSERT_TRUE(noisy);
  const Deviation n = deviation_of(plan, *noisy);
  EXPECT_NEAR(n.entry_mm, 1.0, 0.1);
  EXPECT_NEAR(n.angle_deg, 5.0, 0.5);
  EXPECT_NEAR(n.depth_error_mm, 0.5, 0.1);
  EXPECT_NEAR(n.apex_lateral_mm, lateral, 0.15);
  EXPECT_LT(noisy->rms_from_axis_mm, 0.15);

  // A hole on the plan: no deviation.
  const Deviation on_plan =
      deviation_of(plan, *find_hole(plan, scripted_drilling(plan, 0, 0, 0, 0)));
  EXPECT_NEAR(on_plan.entry_mm + on_plan.apex_mm + on_plan.angle_deg, 0, 1e-9);
}

TEST(FinalHole, NoHoleIsSaidSo) {
  const config::CasePlan plan = vertical_plan();
  std::vector<Vector3d> hovering;
  hovering.reserve(31);
  for (int i = 0; i < 30; ++i) hovering.push_back(entry_of(plan) + Vector3d(0.1 * i, 0, 2));
  std::string why;
  EXPECT_FALSE(find_hole(plan, hovering, &why));
  EXPECT_EQ(why, "the drill tip never went past the plan's entry plane (30 positions)");
  hovering.push_back(entry_of(plan) + Vector3d(0, 0, -0.2));
  EXPECT_FALSE(find_hole(plan, hovering, &why));
  EXPECT_NE(why.find("too little for a hole's axis"), std::string::npos) << why;
  EXPECT_FALSE(find_hole(plan, std::vector<Vector3d>{}));
}

}  // namespace
}  // namespace ostd::guidance
