// The shipped example case (config/cases/example/): reproducible from its generator,
// anatomically placed as its comments say, and rendered with the nerve canal in sight.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <unistd.h>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>

#include "overlay/display.hpp"
#include "overlay/renderer.hpp"
#include "tests/overlay/overlay_test_support.hpp"

namespace ostd::overlay {
namespace {

namespace fs = std::filesystem;
using Eigen::Vector3d;

std::string slurp(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

const SceneObject& find(const std::vector<SceneObject>& objects, const std::string& name) {
  for (const auto& object : objects) {
    if (object.name == name) return object;
  }
  throw std::runtime_error("the example case has no object " + name);
}

std::vector<Vector3d> in_marker(const SceneObject& object) {
  std::vector<Vector3d> out;
  for (const auto& p : object.mesh.positions) {
    out.push_back((object.T_marker_object * p.cast<double>().homogeneous()).head<3>());
  }
  return out;
}

TEST(ExampleCase, ShippedMeshesAreWhatTheGeneratorMakes) {
  const fs::path dir =
      fs::temp_directory_path() / ("ostd_example_case_" + std::to_string(getpid()));
  fs::remove_all(dir);
  const std::string command =
      std::string("'") + OSTD_MAKE_EXAMPLE_CASE + "' '" + dir.string() + "' > /dev/null";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  for (const char* name : {"jaw.ply", "nerve_canal.ply", "implant.ply", "surgical_guide.ply"}) {
    SCOPED_TRACE(name);
    const std::string made = slurp(dir / name);
    const std::string shipped = slurp(test::example_case_dir() / name);
    ASSERT_FALSE(made.empty());
    EXPECT_TRUE(made == shipped) << "config/cases/example/" << name
                                 << " differs from what make_example_case writes; "
                                 << "rerun it into config/cases/example";
  }
  fs::remove_all(dir);
}

TEST(ExampleCase, JawLiesOnTheMarkerPlaneJustBelowTheMarker) {
  const auto objects = test::load_case(test::example_case_dir() / "case.toml");
  Vector3d low = Vector3d::Constant(std::numeric_limits<double>::infinity());
  Vector3d high = -low;
  for (const auto& p : in_marker(find(objects, "jaw"))) {
    low = low.cwiseMin(p);
    high = high.cwiseMax(p);
  }
  EXPECT_NEAR(high.x() - low.x(), 50, 3);  // arch width
  EXPECT_NEAR(high.y() - low.y(), 44, 3);  // arch depth
  EXPECT_NEAR(high.z() - low.z(), 25, 1);  // base to crowns
  EXPECT_NEAR(low.z(), 0, 0.01);           // on the marker's plane
  EXPECT_LT(high.y(), -25);                // clear of the 50 mm marker, below it
  EXPECT_GT(high.y(), -30);                // but next to it
  EXPECT_NEAR(low.x() + high.x(), 0, 1);   // centred under it
}

TEST(ExampleCase, ImplantApexKeepsASafeGapAboveTheNerveCanal) {
  const auto objects = test::load_case(test::example_case_dir() / "case.toml");
  const auto implant = in_marker(find(objects, "implant"));
  const auto canal = in_marker(find(objects, "nerve_canal"));
  double gap = std::numeric_limits<double>::infinity();
  for (const auto& a : implant) {
    for (const auto& b : canal) gap = std::min(gap, (a - b).norm());
  }
  // Vertex to vertex overestimates the surface gap by at most the meshes' spacing.
  EXPECT_GT(gap, 1.9);
  EXPECT_LT(gap, 2.5);
  // 10 mm long, and its apex well above the jaw's base.
  double top = -1e9, bottom = 1e9;
  for (const auto& p : implant) {
    top = std::max(top, p.z());
    bottom = std::min(bottom, p.z());
  }
  EXPECT_NEAR(top - bottom, 10.0, 0.01);
  EXPECT_GT(bottom, 5.0);
  // On the patient's left side (+x), where tooth 36 is.
  EXPECT_GT(implant.front().x(), 10.0);
}

TEST(ExampleCase, GuideSleeveBoreIsOnTheImplantAxis) {
  const auto objects = test::load_case(test::example_case_dir() / "case.toml");
  const SceneObject& implant = find(objects, "implant");
  const Vector3d axis_point = implant.T_marker_object.block<3, 1>(0, 3);
  const Vector3d axis = implant.T_marker_object.block<3, 1>(0, 2);
  int on_bore = 0;
  for (const auto& p : in_marker(find(objects, "surgical_guide"))) {
    const Vector3d d = p - axis_point;
    const double radial = (d - d.dot(axis) * axis).norm();
    EXPECT_GT(radial, 2.45) << "the guide blocks the drill's path at " << p.transpose();
    if (std::abs(radial - 2.5) < 0.01) ++on_bore;
  }
  EXPECT_GE(on_bore, 48) << "no sleeve bore of 2.5 mm radius around the implant axis";
}

TEST(ExampleCase, RendersWithTheYellowNerveCanalInSight) {
  const auto objects = test::load_case(test::example_case_dir() / "case.toml");
  // The trainee's eye ~175 mm from the jaw, above it, in front and to the patient's left,
  // so the left side with the implant site and the canal faces the eye.
  const Vector3d jaw_centre(0, -50, 12);
  const test::Matrix34d P = test::look_at(
      test::display_intrinsics(), jaw_centre + Vector3d(65, -95, 125), jaw_centre, {0, 1, 0});
  const auto display = open_offscreen_display(test::kWidth, test::kHeight);
  Renderer renderer(*display, objects);

  // Drawn twice: the second frame must not depend on state left by the first. Its
  // speed is measured in `make bench` (BM_RenderExampleCase430x240), not here.
  renderer.draw({P, TrackingState::kTracking, 1.0});
  display->present();
  renderer.draw({P, TrackingState::kTracking, 1.0});
  display->present();

  const cv::Mat picture = display->read_pixels();
  std::printf("example case picture: %s\n", test::write_png(picture, "example_case.png").c_str());

  // Yellow: red and green high, blue well under them (the jaw and guide are not).
  int yellow = 0;
  Eigen::Vector2d yellow_sum(0, 0);
  for (int row = 0; row < picture.rows; ++row) {
    for (int col = 0; col < picture.cols; ++col) {
      const auto& p = picture.at<cv::Vec4b>(row, col);
      if (p[0] > 120 && p[1] > 100 && p[2] < 0.6 * p[1]) {
        ++yellow;
        yellow_sum += Eigen::Vector2d(col, row);
      }
    }
  }
  ASSERT_GT(yellow, 40) << "the nerve canal's yellow is not in the picture";
  // Where the canal is: the patient's left, which this view puts on the right.
  Eigen::Vector3d canal_centre = Vector3d::Zero();
  const auto canal = in_marker(find(objects, "nerve_canal"));
  for (const auto& p : canal) canal_centre += p / static_cast<double>(canal.size());
  const Eigen::Vector2d expected = test::project(P, canal_centre);
  const Eigen::Vector2d centroid = yellow_sum / yellow;
  EXPECT_LT((centroid - expected).norm(), 15.0)
      << "yellow at " << centroid.transpose() << ", canal projects to " << expected.transpose();
  EXPECT_GT(centroid.x(), test::project(P, jaw_centre).x() + 20);

  // The jaw fills a sensible part of the display and leaves its border black.
  const int drawn = test::lit_pixels(picture);
  EXPECT_GT(drawn, picture.total() / 20);
  EXPECT_LT(drawn, picture.total() / 2);
}

}  // namespace
}  // namespace ostd::overlay
