#include "daemon/capture/sim_scene.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include <Eigen/Dense>
#include <opencv2/aruco.hpp>

#include "daemon/common/aruco_dictionary.hpp"
#include "daemon/common/error.hpp"

namespace ostd::capture {

namespace {

// Quiet zone around the marker's black border, in cells. ArUco needs a light margin to
// find the square's outline; two cells keep the plate's edge out of the corner
// refinement window at the working distance.
constexpr int kQuietCells = 2;
// Plate half-extents as multiples of the marker side: large enough to read as the jaw
// model's base around the marker, small enough to stay in view over the table's range.
constexpr double kPlateHalfX = 1.5;
constexpr double kPlateHalfY = 1.1;

Eigen::Matrix2d distortion_jacobian(const std::array<double, 5>& d, const Eigen::Vector2d& xy) {
  const double k1 = d[0], k2 = d[1], p1 = d[2], p2 = d[3], k3 = d[4];
  const double x = xy.x(), y = xy.y();
  const double r2 = x * x + y * y;
  const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
  const double dradial = 2 * k1 + r2 * (4 * k2 + r2 * 6 * k3);  // d(radial)/d(x) = dradial·x
  Eigen::Matrix2d J;
  J(0, 0) = radial + dradial * x * x + 2 * p1 * y + 6 * p2 * x;
  J(0, 1) = dradial * x * y + 2 * p1 * x + 2 * p2 * y;
  J(1, 0) = J(0, 1);
  J(1, 1) = radial + dradial * y * y + 6 * p1 * y + 2 * p2 * x;
  return J;
}

// One Newton step of distort(x, y) = (xd, yd), written out for the supersampling loop,
// which runs it some hundred thousand times a frame.
struct DistortionStep {
  double k1, k2, p1, p2, k3;
  explicit DistortionStep(const SimCamera& c)
      : k1(c.dist[0]), k2(c.dist[1]), p1(c.dist[2]), p2(c.dist[3]), k3(c.dist[4]) {}
  void apply(double xd, double yd, double& x, double& y) const {
    const double r2 = x * x + y * y;
    const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
    const double dradial = 2 * k1 + r2 * (4 * k2 + r2 * 6 * k3);
    const double ex = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) - xd;
    const double ey = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y - yd;
    const double a = radial + dradial * x * x + 2 * p1 * y + 6 * p2 * x;
    const double b = dradial * x * y + 2 * p1 * x + 2 * p2 * y;
    const double d = radial + dradial * y * y + 6 * p1 * y + 2 * p2 * x;
    const double inv_det = 1.0 / (a * d - b * b);
    x -= (d * ex - b * ey) * inv_det;
    y -= (a * ey - b * ex) * inv_det;
  }
};

}  // namespace

SimCamera SimCamera::from(const config::SimConfig& sim) {
  SimCamera c;
  c.fx = sim.intrinsics[0];
  c.skew = sim.intrinsics[1];
  c.cx = sim.intrinsics[2];
  c.fy = sim.intrinsics[3];
  c.cy = sim.intrinsics[4];
  c.dist = sim.distortion;
  return c;
}

bool SimCamera::distorted() const {
  for (double k : dist) {
    if (k != 0.0) return true;
  }
  return false;
}

Eigen::Vector2d SimCamera::distort(const Eigen::Vector2d& xy) const {
  const double k1 = dist[0], k2 = dist[1], p1 = dist[2], p2 = dist[3], k3 = dist[4];
  const double x = xy.x(), y = xy.y();
  const double r2 = x * x + y * y;
  const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
  return {x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
          y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y};
}

Eigen::Vector2d SimCamera::project(const Eigen::Vector3d& p_cam) const {
  const Eigen::Vector2d d = distort({p_cam.x() / p_cam.z(), p_cam.y() / p_cam.z()});
  return {fx * d.x() + skew * d.y() + cx, fy * d.y() + cy};
}

Eigen::Vector2d SimCamera::pixel_to_distorted(double u, double v) const {
  const double yd = (v - cy) / fy;
  return {(u - cx - skew * yd) / fx, yd};
}

bool SimCamera::undistort(const Eigen::Vector2d& xd, const Eigen::Vector2d& guess,
                          Eigen::Vector2d& xy) const {
  // Tolerance on the residual in normalised units: 1e-13 is ~5e-11 px at f = 520.
  constexpr double kTol2 = 1e-26;
  Eigen::Vector2d x = guess;
  Eigen::Vector2d r = distort(x) - xd;
  double e = r.squaredNorm();
  for (int it = 0; it < 60 && e > kTol2; ++it) {
    const Eigen::Matrix2d J = distortion_jacobian(dist, x);
    const double det = J.determinant();
    if (!(det > 1e-12)) return false;  // at or past the fold: not the lens's own branch
    const Eigen::Vector2d step = J.inverse() * r;
    // Backtracking keeps far guesses from overshooting onto the other branch.
    bool improved = false;
    for (double a = 1.0; a > 1e-6; a *= 0.5) {
      const Eigen::Vector2d xn = x - a * step;
      const Eigen::Vector2d rn = distort(xn) - xd;
      if (rn.squaredNorm() < e) {
        x = xn;
        r = rn;
        e = rn.squaredNorm();
        improved = true;
        break;
      }
    }
    if (!improved) break;
  }
  if (e > 1e-22 || !(distortion_jacobian(dist, x).determinant() > 0)) return false;
  xy = x;
  return true;
}

SimScene::SimScene(int width, int height, const config::SimConfig& sim,
                   const config::TrackingConfig& tracking)
    : width_(width), height_(height), camera_(SimCamera::from(sim)), exposure_(sim.exposure) {
  if (width <= 0 || height <= 0) {
    throw Error("sim: image size " + std::to_string(width) + "x" + std::to_string(height) +
                " must be positive");
  }
  if (!(camera_.fx > 0) || !(camera_.fy > 0)) {
    throw Error("sim: intrinsics fx and fy must be positive (order fx, skew, cx, fy, cy)");
  }
  if (!(tracking.marker_size_mm > 0)) throw Error("sim: tracking.marker_size_mm must be positive");
  if (tracking.marker_ids.empty()) throw Error("sim: tracking.marker_ids is empty");

  const cv::Ptr<cv::aruco::Dictionary> dict =
      cv::aruco::getPredefinedDictionary(aruco_dictionary_id(tracking.dictionary));
  const int id = tracking.marker_ids.front();
  if (id < 0 || id >= dict->bytesList.rows) {
    throw Error("sim: marker id " + std::to_string(id) + " is not in " + tracking.dictionary +
                " (ids 0.." + std::to_string(dict->bytesList.rows - 1) + ")");
  }
  // One pixel per cell: bits plus the one-cell black border, row 0 at the marker's top.
  const int marker_cells = dict->markerSize + 2;
  cv::Mat bits;
  cv::aruco::drawMarker(dict, id, marker_cells, bits, 1);

  const double s = tracking.marker_size_mm;
  marker_cells_ = marker_cells;
  cell_ = s / marker_cells;
  marker_half_ = 0.5 * s;
  white_half_ = marker_half_ + kQuietCells * cell_;
  plate_half_x_ = kPlateHalfX * s;
  plate_half_y_ = kPlateHalfY * s;
  invalid_label_ = kFirstCell + marker_cells * marker_cells;

  const auto level = [this](double g) { return static_cast<float>(255.0 * exposure_ * g); };
  label_value_.assign(invalid_label_ + 1, level(kBackground));
  for (int32_t l = kPlateTop; l <= kPlateRight; ++l) label_value_[l] = level(kPlate);
  for (int32_t l = kQuietTop; l <= kQuietRight; ++l) label_value_[l] = level(kWhite);
  for (int row = 0; row < marker_cells; ++row) {
    for (int col = 0; col < marker_cells; ++col) {
      label_value_[kFirstCell + row * marker_cells + col] =
          level(bits.at<uint8_t>(row, col) > 127 ? kWhite : kBlack);
    }
  }

  for (int k = 0; k < kSubsamples; ++k) {
    const double fx = (k + 0.5) / kSubsamples;
    const double fy = ((k * kLatticeStep) % kSubsamples + 0.5) / kSubsamples;
    subsamples_.push_back({fx, fy, (1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy});
  }

  // Rays through pixel corners, solved once. Each solve starts from its left (or upper)
  // neighbour, so a strongly distorting lens is followed continuously from the image
  // corner instead of guessed afresh.
  const int cw = width_ + 1, ch = height_ + 1;
  corner_rays_.assign(static_cast<size_t>(cw) * ch, Eigen::Vector2d::Zero());
  ray_ok_.assign(corner_rays_.size(), 0);
  corner_labels_.assign(corner_rays_.size(), invalid_label_);
  const bool distorted = camera_.distorted();
  for (int v = 0; v < ch; ++v) {
    for (int u = 0; u < cw; ++u) {
      const size_t k = static_cast<size_t>(v) * cw + u;
      const Eigen::Vector2d xd = camera_.pixel_to_distorted(u - 0.5, v - 0.5);
      if (!distorted) {
        corner_rays_[k] = xd;
        ray_ok_[k] = 1;
        continue;
      }
      Eigen::Vector2d guess = xd;
      if (u > 0 && ray_ok_[k - 1]) {
        guess = corner_rays_[k - 1];
      } else if (v > 0 && ray_ok_[k - cw]) {
        guess = corner_rays_[k - cw];
      }
      ray_ok_[k] = camera_.undistort(xd, guess, corner_rays_[k]) ? 1 : 0;
    }
  }
}

int32_t SimScene::label(const Eigen::Matrix3d& G, double x, double y) const {
  const double w = G(2, 0) * x + G(2, 1) * y + G(2, 2);
  if (!(w > 0)) return invalid_label_;  // the ray meets the plane behind the camera
  const double mx = (G(0, 0) * x + G(0, 1) * y + G(0, 2)) / w;
  const double my = (G(1, 0) * x + G(1, 1) * y + G(1, 2)) / w;
  const double ax = std::abs(mx), ay = std::abs(my);
  // Outside in: each test leaves a rectangle, and what it cuts off is a convex strip.
  if (ay >= plate_half_y_) return my > 0 ? kBgTop : kBgBottom;
  if (ax >= plate_half_x_) return mx < 0 ? kBgLeft : kBgRight;
  if (ay >= white_half_) return my > 0 ? kPlateTop : kPlateBottom;
  if (ax >= white_half_) return mx < 0 ? kPlateLeft : kPlateRight;
  if (ay >= marker_half_) return my > 0 ? kQuietTop : kQuietBottom;
  if (ax >= marker_half_) return mx < 0 ? kQuietLeft : kQuietRight;
  // Marker cells: column from the left edge, row from the top edge (y is up).
  const int last = marker_cells_ - 1;
  const int col = std::min(last, static_cast<int>((mx + marker_half_) / cell_));
  const int row = std::min(last, static_cast<int>((marker_half_ - my) / cell_));
  return kFirstCell + row * marker_cells_ + col;
}

void SimScene::render(const Eigen::Matrix4d& T_cam_marker, cv::Mat& out) {
  out.create(height_, width_, CV_32FC1);
  supersampled_ = 0;

  // A marker-plane point (mx, my, 0) lands on the normalised ray H·(mx, my, 1) with
  // H = [r1 r2 t]; its inverse G takes a ray back to the plane, and the third component
  // of G·(x, y, 1) is 1/depth, positive when the plane is in front of the camera.
  Eigen::Matrix3d H;
  H.col(0) = T_cam_marker.block<3, 1>(0, 0);
  H.col(1) = T_cam_marker.block<3, 1>(0, 1);
  H.col(2) = T_cam_marker.block<3, 1>(0, 3);
  // det H is the plane's distance from the camera centre: zero when seen edge-on.
  if (!(std::abs(H.determinant()) > 1e-9)) {
    out.setTo(label_value_[invalid_label_]);
    return;
  }
  const Eigen::Matrix3d G = H.inverse();

  const int cw = width_ + 1;
  for (size_t k = 0; k < corner_rays_.size(); ++k) {
    corner_labels_[k] =
        ray_ok_[k] ? label(G, corner_rays_[k].x(), corner_rays_[k].y()) : invalid_label_;
  }

  const double inv_n2 = 1.0 / static_cast<double>(subsamples_.size());
  const bool distorted = camera_.distorted();
  const DistortionStep newton(camera_);
  for (int v = 0; v < height_; ++v) {
    float* row = out.ptr<float>(v);
    const int32_t* top = &corner_labels_[static_cast<size_t>(v) * cw];
    const int32_t* bottom = top + cw;
    for (int u = 0; u < width_; ++u) {
      const int32_t a = top[u];
      if (a == top[u + 1] && a == bottom[u] && a == bottom[u + 1]) {
        row[u] = label_value_[a];
        continue;
      }
      ++supersampled_;
      const size_t k00 = static_cast<size_t>(v) * cw + u, k01 = k00 + cw;
      const bool corners_ok = ray_ok_[k00] && ray_ok_[k00 + 1] && ray_ok_[k01] && ray_ok_[k01 + 1];
      const Eigen::Vector2d& c00 = corner_rays_[k00];
      const Eigen::Vector2d& c10 = corner_rays_[k00 + 1];
      const Eigen::Vector2d& c01 = corner_rays_[k01];
      const Eigen::Vector2d& c11 = corner_rays_[k01 + 1];
      double sum = 0;
      for (const Subsample& s : subsamples_) {
        double x = s.w00 * c00.x() + s.w10 * c10.x() + s.w01 * c01.x() + s.w11 * c11.x();
        double y = s.w00 * c00.y() + s.w10 * c10.y() + s.w01 * c01.y() + s.w11 * c11.y();
        if (distorted) {
          const Eigen::Vector2d xd = camera_.pixel_to_distorted(u - 0.5 + s.fx, v - 0.5 + s.fy);
          if (corners_ok) {
            // Bilinear interpolation of the corner rays is within ~1e-4 px of the true
            // ray; one Newton step brings that to ~1e-9 px.
            newton.apply(xd.x(), xd.y(), x, y);
          } else {
            Eigen::Vector2d ray;
            if (!camera_.undistort(xd, xd, ray)) {
              sum += label_value_[invalid_label_];
              continue;
            }
            x = ray.x();
            y = ray.y();
          }
        }
        sum += label_value_[label(G, x, y)];
      }
      row[u] = static_cast<float>(sum * inv_n2);
    }
  }
}

}  // namespace ostd::capture
