#pragma once
// Helpers for the overlay tests: hand-made projections, small fiducial meshes, finding a
// colour in a read-back picture, and the example case as scene objects.
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "overlay/mesh.hpp"
#include "overlay/renderer.hpp"

namespace ostd::overlay::test {

using Matrix34d = Eigen::Matrix<double, 3, 4>;

// The display the renderer drives on the box (Kopin 0.26 in LCoS), and an intrinsic
// matrix like the paper's Table 1 with its principal point moved onto that display.
inline constexpr int kWidth = 430;
inline constexpr int kHeight = 240;
Eigen::Matrix3d display_intrinsics();

// P = K [R | t] for an eye at `eye` (marker mm) looking at `target`, with marker
// direction `up` appearing upward (toward v = 0). R, t follow OpenCV: camera x right,
// y down, z forward.
Matrix34d look_at(const Eigen::Matrix3d& K, const Eigen::Vector3d& eye,
                  const Eigen::Vector3d& target, const Eigen::Vector3d& up);

// P X, dehomogenised: OpenCV pixel coordinates (u right, v down, (0,0) the top-left
// pixel's centre).
Eigen::Vector2d project(const Matrix34d& P, const Eigen::Vector3d& X);

// A square of side 2·half in its object's xy plane, normal +z.
Mesh square(double half);

SceneObject unlit(const std::string& name, const Mesh& mesh, const Eigen::Vector3f& rgb,
                  const Eigen::Vector3d& position, float alpha = 1.0f);

struct Blob {
  int pixels = 0;
  Eigen::Vector2d centroid{0, 0};  // (column, row), pixel centres at integers
};
// Pixels whose RGB is within `tolerance` of `rgb` in every channel.
Blob find_colour(const cv::Mat& rgba, const cv::Vec3b& rgb, int tolerance = 0);

// Pixels with any non-zero colour channel.
int lit_pixels(const cv::Mat& rgba);

// The case file's objects, read with the same meaning as the config parser gives them:
// T = Trans · Rz · Ry · Rx, angles in degrees, meshes relative to the file's folder.
std::vector<SceneObject> load_case(const std::filesystem::path& case_toml);

// Writes an RGBA picture as PNG next to the test binary, for a person to look at.
std::filesystem::path write_png(const cv::Mat& rgba, const std::string& name);

std::filesystem::path example_case_dir();

}  // namespace ostd::overlay::test
