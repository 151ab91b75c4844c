// The example jaw's CT (tests/generators/make_example_ct: the case's meshes voxelised into a
// DICOM series written through GDCM, with the scanner's frame turned and moved against the
// case's) read by ostd, placed in the case frame, and drawn: the canal in the scan lands
// where the canal mesh lands, placed by the known transform and by the fiducial beads
// found in the scan.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <toml++/toml.h>
#include <opencv2/core.hpp>

#include "daemon/volume/dicom_series.hpp"
#include "daemon/volume/registration.hpp"
#include "overlay/display.hpp"
#include "overlay/renderer.hpp"
#include "tests/overlay/overlay_test_support.hpp"

namespace ostd::volume {
namespace {

namespace fs = std::filesystem;

struct ExampleCt {
  fs::path dir;
  Volume scan;
  Eigen::Matrix4d T_case_patient;
  std::vector<Eigen::Vector3d> beads_scan, beads_case;
};

// Made once for the whole test program: a few seconds.
const ExampleCt& example_ct() {
  static const ExampleCt ct = [] {
    ExampleCt c;
    c.dir = fs::temp_directory_path() / ("ostd_example_ct_" + std::to_string(getpid()));
    fs::remove_all(c.dir);
    const std::string command = std::string("'") + OSTD_MAKE_EXAMPLE_CT + "' '" + OSTD_SOURCE_DIR +
                                "/config/cases/example' '" + c.dir.string() + "' > /dev/null";
    if (std::system(command.c_str()) != 0) throw std::runtime_error("failed: " + command);
    c.scan = read_dicom_series(c.dir);
    const toml::table geometry = toml::parse_file((c.dir / "geometry.toml").string());
    const toml::array& T = *geometry["T_case_patient"].as_array();
    for (int i = 0; i < 16; ++i)
      c.T_case_patient(i / 4, i % 4) = T[static_cast<std::size_t>(i)].value_or(0.0);
    for (const toml::node& bead : *geometry["bead"].as_array()) {
      const auto get = [&](const char* key) {
        const toml::array& a = *bead.as_table()->get(key)->as_array();
        return Eigen::Vector3d(a[0].value_or(0.0), a[1].value_or(0.0), a[2].value_or(0.0));
      };
      c.beads_scan.push_back(get("scan_mm"));
      c.beads_case.push_back(get("case_mm"));
    }
    fs::remove_all(c.dir);
    return c;
  }();
  return ct;
}

// A bead's centre as found in the scan: the centroid of the voxels above 2000 HU within
// 3 mm of where it was put (a person picks it about there; the scan says exactly where).
Eigen::Vector3d find_bead(const Volume& v, const Eigen::Vector3d& near) {
  const Eigen::Matrix4d T = v.T_patient_voxel;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double weight = 0;
  for (int k = 0; k < v.nz; ++k) {
    for (int j = 0; j < v.ny; ++j) {
      for (int i = 0; i < v.nx; ++i) {
        const float hu = v.at(i, j, k);
        if (hu < 2000) continue;
        const Eigen::Vector3d p = (T * Eigen::Vector4d(i, j, k, 1)).head<3>();
        if ((p - near).norm() > 3.0) continue;
        sum += (hu + 1000.0) * p;
        weight += hu + 1000.0;
      }
    }
  }
  return sum / weight;
}

overlay::VolumeImage image_in_case(const Volume& v, const Eigen::Matrix4d& T_case_patient) {
  overlay::VolumeImage image;
  image.nx = v.nx;
  image.ny = v.ny;
  image.nz = v.nz;
  image.values = v.values;
  image.T_marker_voxel = T_case_patient * v.T_patient_voxel;
  return image;
}

// The view of the example case's overlay test: from above the jaw, a little in front.
overlay::test::Matrix34d view() {
  return overlay::test::look_at(overlay::test::display_intrinsics(), Eigen::Vector3d(0, -130, 180),
                                Eigen::Vector3d(0, -50, 10), Eigen::Vector3d(0, 1, 0));
}

// Pixels that are the canal's yellow: red and green high, blue low.
cv::Mat yellow(const cv::Mat& rgba) {
  cv::Mat mask(rgba.size(), CV_8U, cv::Scalar(0));
  for (int r = 0; r < rgba.rows; ++r) {
    for (int c = 0; c < rgba.cols; ++c) {
      const cv::Vec4b p = rgba.at<cv::Vec4b>(r, c);
      mask.at<uint8_t>(r, c) = (p[0] > 90 && p[1] > 70 && p[2] < 0.45 * p[0]) ? 255 : 0;
    }
  }
  return mask;
}

Eigen::Vector2d centroid(const cv::Mat& mask, int& count) {
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  count = 0;
  for (int r = 0; r < mask.rows; ++r) {
    for (int c = 0; c < mask.cols; ++c) {
      if (!mask.at<uint8_t>(r, c)) continue;
      sum += Eigen::Vector2d(c, r);
      ++count;
    }
  }
  return count ? Eigen::Vector2d(sum / count) : sum;
}

void expect_canal_where_the_mesh_is(const overlay::VolumeImage& image, const std::string& name) {
  std::unique_ptr<overlay::Display> display =
      overlay::open_offscreen_display(overlay::test::kWidth, overlay::test::kHeight);
  overlay::DrawParams params;
  params.P_display_marker = view();
  params.state = overlay::TrackingState::kTracking;
  params.show_state_indicator = false;
  const std::vector<overlay::SceneObject> objects =
      overlay::test::load_case(overlay::test::example_case_dir() / "case.toml");
  std::vector<overlay::SceneObject> canal_only;
  for (const overlay::SceneObject& o : objects) {
    if (o.name == "nerve_canal") canal_only.push_back(o);
  }
  ASSERT_EQ(canal_only.size(), 1u);
  overlay::Renderer mesh(*display, canal_only);
  mesh.draw(params);
  const cv::Mat mesh_picture = display->read_pixels();
  overlay::VolumeRenderOptions options;
  options.transfer = overlay::transfer_preset("canal");
  overlay::Renderer scan(*display, {}, overlay::SceneVolume{image, options});
  scan.draw(params);
  const cv::Mat scan_picture = display->read_pixels();
  overlay::test::write_png(scan_picture, "example_ct_" + name + ".png");
  overlay::test::write_png(mesh_picture, "example_ct_mesh.png");
  int mesh_count = 0, scan_count = 0;
  const cv::Mat a = yellow(mesh_picture), b = yellow(scan_picture);
  const Eigen::Vector2d ca = centroid(a, mesh_count), cb = centroid(b, scan_count);
  cv::Mat both, either;
  cv::bitwise_and(a, b, both);
  cv::bitwise_or(a, b, either);
  const double overlap = static_cast<double>(cv::countNonZero(both)) / cv::countNonZero(either);
  std::printf(
      "%s: canal %d px in the scan, %d px as the mesh, centroids %.2f px apart, "
      "overlap %.2f\n",
      name.c_str(), scan_count, mesh_count, (ca - cb).norm(), overlap);
  ASSERT_GT(mesh_count, 200);
  EXPECT_GT(scan_count, mesh_count / 2);
  EXPECT_LT((ca - cb).norm(), 1.0);
  EXPECT_GT(overlap, 0.6);
}

TEST(ExampleCt, TheScanIsTheSeriesTheGeneratorWrote) {
  const ExampleCt& ct = example_ct();
  EXPECT_EQ(ct.scan.modality, "CT");
  EXPECT_NEAR(ct.scan.spacing_mm().x(), 0.5, 1e-6);
  EXPECT_NEAR(ct.scan.spacing_mm().z(), 0.6, 1e-6);
  EXPECT_EQ(ct.beads_scan.size(), 4u);
}

TEST(ExampleCt, TheCanalInTheScanLandsOnTheCanalMeshWithTheKnownPlacement) {
  const ExampleCt& ct = example_ct();
  expect_canal_where_the_mesh_is(image_in_case(ct.scan, ct.T_case_patient), "known");
}

TEST(ExampleCt, AndWithTheBeadsFoundInTheScanAsFiducials) {
  const ExampleCt& ct = example_ct();
  std::vector<Eigen::Vector3d> found;
  for (const Eigen::Vector3d& b : ct.beads_scan) {
    found.push_back(find_bead(ct.scan, b + Eigen::Vector3d(1.0, -0.8, 0.6)));
  }
  const FiducialFit fit = fit_fiducials(found, ct.beads_case, 0.5);
  std::printf("fiducials: FRE %.3f mm, predicted TRE at the implant site %.3f mm\n", fit.fre_mm,
              fit.predicted_tre_mm(Eigen::Vector3d(17.0, -45.2, 20.5)));
  EXPECT_LT(fit.fre_mm, 0.2);
  // The scan's frame is far away (the scanner's origin), so its placement is compared where
  // it matters: at the implant site, mapped from the scan by both.
  const Eigen::Vector4d site = ct.T_case_patient.inverse() * Eigen::Vector4d(17.0, -45.2, 20.5, 1);
  EXPECT_LT(((fit.T_case_patient - ct.T_case_patient) * site).norm(), 0.3);
  expect_canal_where_the_mesh_is(image_in_case(ct.scan, fit.T_case_patient), "fiducials");
}

}  // namespace
}  // namespace ostd::volume
