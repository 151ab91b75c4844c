#include "tests/overlay/overlay_test_support.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>

#include <toml++/toml.h>
#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace ostd::overlay::test {

Eigen::Matrix3d display_intrinsics() {
  Eigen::Matrix3d K;
  K << 520.7812, -0.1944, 214.5, 0, 520.6107, 119.5, 0, 0, 1;
  return K;
}

Matrix34d look_at(const Eigen::Matrix3d& K, const Eigen::Vector3d& eye,
                  const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = z.cross(up).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R_camera_marker;
  R_camera_marker.row(0) = x.transpose();
  R_camera_marker.row(1) = y.transpose();
  R_camera_marker.row(2) = z.transpose();
  Matrix34d Rt;
  Rt.leftCols<3>() = R_camera_marker;
  Rt.col(3) = -R_camera_marker * eye;
  return K * Rt;
}

Eigen::Vector2d project(const Matrix34d& P, const Eigen::Vector3d& X) {
  return (P * X.homogeneous()).hnormalized();
}

Mesh square(double half) {
  const auto h = static_cast<float>(half);
  Mesh mesh;
  mesh.positions = {{-h, -h, 0}, {h, -h, 0}, {h, h, 0}, {-h, h, 0}};
  mesh.normals.assign(4, Eigen::Vector3f::UnitZ());
  mesh.indices = {0, 1, 2, 0, 2, 3};
  return mesh;
}

SceneObject unlit(const std::string& name, const Mesh& mesh, const Eigen::Vector3f& rgb,
                  const Eigen::Vector3d& position, float alpha) {
  SceneObject object;
  object.name = name;
  object.mesh = mesh;
  object.rgba << rgb, alpha;
  object.lit = false;
  object.T_marker_object.block<3, 1>(0, 3) = position;
  return object;
}

Blob find_colour(const cv::Mat& rgba, const cv::Vec3b& rgb, int tolerance) {
  Blob blob;
  Eigen::Vector2d sum(0, 0);
  for (int row = 0; row < rgba.rows; ++row) {
    for (int col = 0; col < rgba.cols; ++col) {
      const auto& p = rgba.at<cv::Vec4b>(row, col);
      bool match = true;
      for (int c = 0; c < 3; ++c) match = match && std::abs(int{p[c]} - int{rgb[c]}) <= tolerance;
      if (match) {
        ++blob.pixels;
        sum += Eigen::Vector2d(col, row);
      }
    }
  }
  if (blob.pixels > 0) blob.centroid = sum / blob.pixels;
  return blob;
}

int lit_pixels(const cv::Mat& rgba) {
  int count = 0;
  for (int row = 0; row < rgba.rows; ++row) {
    for (int col = 0; col < rgba.cols; ++col) {
      const auto& p = rgba.at<cv::Vec4b>(row, col);
      if (p[0] != 0 || p[1] != 0 || p[2] != 0) ++count;
    }
  }
  return count;
}

std::vector<SceneObject> load_case(const std::filesystem::path& case_toml) {
  const toml::table file = toml::parse_file(case_toml.string());
  auto numbers = [&](const toml::table& object, const char* key, size_t count) {
    const toml::array* array = object[key].as_array();
    if (array == nullptr || array->size() != count) {
      throw std::runtime_error(case_toml.string() + ": " + key + " needs " + std::to_string(count) +
                               " numbers");
    }
    std::vector<double> out;
    for (const auto& element : *array) out.push_back(element.value<double>().value());
    return out;
  };
  std::vector<SceneObject> objects;
  const toml::array* list = file["object"].as_array();
  if (list == nullptr) throw std::runtime_error(case_toml.string() + ": no [[object]]");
  for (const auto& node : *list) {
    const toml::table& entry = *node.as_table();
    SceneObject object;
    object.name = entry["name"].value<std::string>().value();
    object.mesh = load_mesh(case_toml.parent_path() / entry["mesh"].value<std::string>().value());
    const auto color = numbers(entry, "color", 4);
    object.rgba = Eigen::Vector4d(color[0], color[1], color[2], color[3]).cast<float>();
    object.lit = entry["lit"].value<bool>().value();
    const auto position = numbers(entry, "position_mm", 3);
    const auto rotation = numbers(entry, "rotation_deg", 3);
    constexpr double kRad = std::numbers::pi / 180.0;
    const Eigen::Matrix3d R = (Eigen::AngleAxisd(rotation[2] * kRad, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(rotation[1] * kRad, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(rotation[0] * kRad, Eigen::Vector3d::UnitX()))
                                  .toRotationMatrix();
    object.T_marker_object.topLeftCorner<3, 3>() = R;
    object.T_marker_object.block<3, 1>(0, 3) =
        Eigen::Vector3d(position[0], position[1], position[2]);
    objects.push_back(std::move(object));
  }
  return objects;
}

std::filesystem::path write_png(const cv::Mat& rgba, const std::string& name) {
  std::filesystem::path file = std::filesystem::path(OSTD_TEST_OUTPUT_DIR) / name;
  cv::Mat bgra;
  cv::cvtColor(rgba, bgra, cv::COLOR_RGBA2BGRA);
  cv::imwrite(file.string(), bgra);
  return file;
}

std::filesystem::path example_case_dir() {
  return std::filesystem::path(OSTD_SOURCE_DIR) / "config" / "cases" / "example";
}

}  // namespace ostd::overlay::test
