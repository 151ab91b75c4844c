#include "tests/calibration/board_views.hpp"

#include <cmath>
#include <stdexcept>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/common/aruco_dictionary.hpp"

namespace ostd::calibration::testing {

namespace {

// Grey levels of 255: toner black, paper white, and a mid-grey desk behind the board.
constexpr float kBlack = 0.08f * 255;
constexpr float kWhite = 0.90f * 255;
constexpr float kDesk = 0.35f * 255;

// The same supersampling lattice as the simulated camera (see SimScene): 89 points whose
// x and y both run through all 89 values (k + 0.5)/89, so an edge is placed within
// 1/178 px in either direction without a bias towards the pixel's corner.
constexpr int kSubsamples = capture::SimScene::kSubsamples;
constexpr int kLatticeStep = capture::SimScene::kLatticeStep;

// Labels of the plane's pieces; the per-square and per-cell labels follow these.
enum : int32_t { kDeskFirst = 0, kMarginFirst = 4, kInvalid = 8, kFirstSquare = 9 };

// Which of four rectangles around `inner` holds (x, y), a point of the outer area that is
// not in `inner`: the two full-width bands first, then the two side pieces between them.
// Each piece is convex, which is what lets a pixel with four equal corner labels be filled
// without sampling its inside.
int32_t strip(const cv::Rect2d& inner, double x, double y) {
  if (y < inner.y) return 0;
  if (y >= inner.y + inner.height) return 1;
  return x < inner.x ? 2 : 3;
}

bool inside(const cv::Rect2d& r, double x, double y) {
  return x >= r.x && x < r.x + r.width && y >= r.y && y < r.y + r.height;
}

}  // namespace

TruthCamera webcam_truth() {
  TruthCamera t;
  t.K = {525.0, 515.0, 327.5, 236.0, 0.0};
  t.dist = {-0.18, 0.10, 0.0015, -0.0010, 0.0};
  return t;
}

BoardRenderer::BoardRenderer(const TruthCamera& camera, const BoardSpec& board)
    : truth_(camera), board_(board) {
  camera_.fx = camera.K.fx;
  camera_.fy = camera.K.fy;
  camera_.cx = camera.K.cx;
  camera_.cy = camera.K.cy;
  camera_.skew = camera.K.skew;
  camera_.dist = {camera.dist.k1, camera.dist.k2, camera.dist.p1, camera.dist.p2, camera.dist.k3};

  const double s = board.square_mm;
  if (board.kind == BoardKind::kCheckerboard) {
    // Inner corner (0, 0) is the board origin, so the squares start one square before it.
    squares_x_ = board.cols + 1;
    squares_y_ = board.rows + 1;
    squares_ = cv::Rect2d(-s, -s, squares_x_ * s, squares_y_ * s);
  } else {
    squares_x_ = board.cols;
    squares_y_ = board.rows;
    squares_ = cv::Rect2d(0, 0, squares_x_ * s, squares_y_ * s);
  }
  // Detectors need a light quiet zone round the outermost squares.
  const double margin = 0.6 * s;
  paper_ = cv::Rect2d(squares_.x - margin, squares_.y - margin, squares_.width + 2 * margin,
                      squares_.height + 2 * margin);

  const int squares = squares_x_ * squares_y_;
  square_black_.assign(squares, 0);
  square_marker_.assign(squares, -1);
  value_.assign(kFirstSquare + 4 * squares, kWhite);
  for (int l = kDeskFirst; l < kDeskFirst + 4; ++l) value_[l] = kDesk;
  value_[kInvalid] = kDesk;

  if (board.kind == BoardKind::kCheckerboard) {
    for (int j = 0; j < squares_y_; ++j) {
      for (int i = 0; i < squares_x_; ++i) square_black_[j * squares_x_ + i] = (i + j) % 2 == 0;
    }
  } else {
    // The markers where OpenCV's own board object puts them, with the bits of their ids,
    // so the rendering cannot drift from what the detector expects. A square without a
    // marker is a black one.
    const cv::Ptr<cv::aruco::CharucoBoard> cb = cv::aruco::CharucoBoard::create(
        board.cols, board.rows, static_cast<float>(board.square_mm),
        static_cast<float>(board.marker_mm),
        cv::aruco::getPredefinedDictionary(aruco_dictionary_id(board.dictionary)));
    const int cells = cb->dictionary->markerSize + 2;
    for (size_t m = 0; m < cb->objPoints.size(); ++m) {
      const std::vector<cv::Point3f>& c = cb->objPoints[m];
      Marker mk;
      mk.c0 = {c[0].x, c[0].y};
      mk.ex = Eigen::Vector2d(c[1].x - c[0].x, c[1].y - c[0].y) / cells;
      mk.ey = Eigen::Vector2d(c[3].x - c[0].x, c[3].y - c[0].y) / cells;
      mk.cells = cells;
      mk.first_label = static_cast<int>(value_.size());
      cv::Mat bits;
      cv::aruco::drawMarker(cb->dictionary, cb->ids[m], cells, bits, 1);
      for (int row = 0; row < cells; ++row) {
        for (int col = 0; col < cells; ++col) {
          value_.push_back(bits.at<uint8_t>(row, col) > 127 ? kWhite : kBlack);
        }
      }
      const Eigen::Vector2d centre = mk.c0 + 0.5 * cells * (mk.ex + mk.ey);
      const int i = static_cast<int>(std::floor(centre.x() / s));
      const int j = static_cast<int>(std::floor(centre.y() / s));
      square_marker_[j * squares_x_ + i] = static_cast<int>(markers_.size());
      markers_.push_back(mk);
    }
    for (int k = 0; k < squares; ++k) square_black_[k] = square_marker_[k] < 0;
  }
  for (int k = 0; k < squares; ++k) {
    if (square_black_[k]) value_[kFirstSquare + 4 * k] = kBlack;
  }

  // Rays through the pixel corners (u − 0.5, v − 0.5), inverted through the lens once;
  // each solve starts from its left neighbour, which follows the lens continuously.
  const int cw = truth_.width + 1, ch = truth_.height + 1;
  corner_rays_.assign(static_cast<size_t>(cw) * ch, Eigen::Vector2d::Zero());
  ray_ok_.assign(corner_rays_.size(), 0);
  for (int v = 0; v < ch; ++v) {
    for (int u = 0; u < cw; ++u) {
      const size_t k = static_cast<size_t>(v) * cw + u;
      const Eigen::Vector2d xd = camera_.pixel_to_distorted(u - 0.5, v - 0.5);
      const Eigen::Vector2d guess = u > 0 && ray_ok_[k - 1] ? corner_rays_[k - 1] : xd;
      ray_ok_[k] = camera_.undistort(xd, guess, corner_rays_[k]) ? 1 : 0;
    }
  }
}

int32_t BoardRenderer::label(double x, double y) const {
  if (!inside(paper_, x, y)) return kDeskFirst + strip(paper_, x, y);
  if (!inside(squares_, x, y)) return kMarginFirst + strip(squares_, x, y);
  const double s = board_.square_mm;
  const int i = std::min(squares_x_ - 1, static_cast<int>((x - squares_.x) / s));
  const int j = std::min(squares_y_ - 1, static_cast<int>((y - squares_.y) / s));
  const int sq = j * squares_x_ + i;
  const int m = square_marker_[sq];
  if (m < 0) return kFirstSquare + 4 * sq;
  const Marker& mk = markers_[m];
  const Eigen::Vector2d d = Eigen::Vector2d(x, y) - mk.c0;
  const double a = d.dot(mk.ex) / mk.ex.squaredNorm();
  const double b = d.dot(mk.ey) / mk.ey.squaredNorm();
  if (a >= 0 && a < mk.cells && b >= 0 && b < mk.cells) {
    return mk.first_label + static_cast<int>(b) * mk.cells + static_cast<int>(a);
  }
  // The white surround of the marker, cut into four rectangles like the margins.
  const double x0 = std::min(mk.c0.x(), mk.c0.x() + mk.cells * (mk.ex.x() + mk.ey.x()));
  const double y0 = std::min(mk.c0.y(), mk.c0.y() + mk.cells * (mk.ex.y() + mk.ey.y()));
  const double side = board_.marker_mm;
  return kFirstSquare + 4 * sq + strip(cv::Rect2d(x0, y0, side, side), x, y);
}

cv::Mat BoardRenderer::render(const Eigen::Matrix4d& T, const ImagingOptions& options) const {
  const int w = truth_.width, h = truth_.height, cw = w + 1;
  // A board point (x, y, 0) lies on the ray H (x, y, 1) with H = [r1 r2 t]; G = H⁻¹ takes
  // a ray back to the board, its third component being positive in front of the camera.
  Eigen::Matrix3d H;
  H.col(0) = T.block<3, 1>(0, 0);
  H.col(1) = T.block<3, 1>(0, 1);
  H.col(2) = T.block<3, 1>(0, 3);
  const Eigen::Matrix3d G = H.inverse();
  const auto plane_label = [&](const Eigen::Vector2d& ray) {
    const Eigen::Vector3d p = G * Eigen::Vector3d(ray.x(), ray.y(), 1.0);
    return p.z() > 0 ? label(p.x() / p.z(), p.y() / p.z()) : int32_t{kInvalid};
  };

  std::vector<int32_t> corner_label(corner_rays_.size());
  for (size_t k = 0; k < corner_rays_.size(); ++k) {
    corner_label[k] = ray_ok_[k] ? plane_label(corner_rays_[k]) : int32_t{kInvalid};
  }
  cv::Mat radiance(h, w, CV_32FC1);
  for (int v = 0; v < h; ++v) {
    float* row = radiance.ptr<float>(v);
    for (int u = 0; u < w; ++u) {
      const size_t k00 = static_cast<size_t>(v) * cw + u, k01 = k00 + cw;
      const int32_t a = corner_label[k00];
      if (a == corner_label[k00 + 1] && a == corner_label[k01] && a == corner_label[k01 + 1]) {
        row[u] = value_[a];
        continue;
      }
      // Bilinear interpolation of the four corner rays is within ~1e-4 px of the exact
      // ray across one pixel, far below the corner noise the tests are about.
      const Eigen::Vector2d &c00 = corner_rays_[k00], &c10 = corner_rays_[k00 + 1];
      const Eigen::Vector2d &c01 = corner_rays_[k01], &c11 = corner_rays_[k01 + 1];
      double sum = 0;
      for (int s = 0; s < kSubsamples; ++s) {
        const double fx = (s + 0.5) / kSubsamples;
        const double fy = ((s * kLatticeStep) % kSubsamples + 0.5) / kSubsamples;
        const Eigen::Vector2d ray =
            (1 - fx) * (1 - fy) * c00 + fx * (1 - fy) * c10 + (1 - fx) * fy * c01 + fx * fy * c11;
        sum += value_[plane_label(ray)];
      }
      row[u] = static_cast<float>(sum / kSubsamples);
    }
  }
  if (options.blur_sigma_px > 0) {
    cv::GaussianBlur(radiance, radiance, cv::Size(0, 0), options.blur_sigma_px);
  }
  if (options.noise_sigma > 0) {
    cv::Mat noise(h, w, CV_32FC1);
    cv::RNG rng(options.seed);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, options.noise_sigma);
    radiance += noise;
  }
  cv::Mat out;
  radiance.convertTo(out, CV_8UC1);  // rounds and saturates, as an 8-bit sensor output does
  return out;
}

std::vector<cv::Point2f> BoardRenderer::project_corners(const Eigen::Matrix4d& T) const {
  std::vector<cv::Point2f> out;
  for (const cv::Point3f& c : board_.corner_positions()) {
    const Eigen::Vector3d p =
        T.topLeftCorner<3, 3>() * Eigen::Vector3d(c.x, c.y, c.z) + T.topRightCorner<3, 1>();
    const Eigen::Vector2d px = camera_.project(p);
    out.emplace_back(static_cast<float>(px.x()), static_cast<float>(px.y()));
  }
  return out;
}

std::vector<Eigen::Matrix4d> BoardRenderer::poses(int count) const {
  const double w = truth_.width, h = truth_.height;
  const double f = 0.5 * (truth_.K.fx + truth_.K.fy);
  // Distances at which the paper spans 75 % to 45 % of the image width.
  const double d_near = f * paper_.width / (0.75 * w);
  const double d_far = f * paper_.width / (0.45 * w);
  const Eigen::Vector3d centre(squares_.x + 0.5 * squares_.width,
                               squares_.y + 0.5 * squares_.height, 0.0);
  // The side of the board a marker is printed to be seen from (a mirrored marker does
  // not decode): its corners 0 → 1 → 3 must run clockwise in the image, as they do in
  // the marker's own picture. OpenCV 4.6 lays its ChArUco board out with y downwards
  // (then no turn is needed), later versions may not; the check covers both.
  Eigen::Matrix3d facing = Eigen::Matrix3d::Identity();
  if (!markers_.empty()) {
    const Marker& m = markers_.front();
    if (m.ex.x() * m.ey.y() - m.ex.y() * m.ey.x() < 0) {
      facing = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).matrix();
    }
  }

  std::vector<Eigen::Matrix4d> out;
  for (int k = 0; k < count; ++k) {
    const int gx = k % 3 - 1, gy = (k / 3) % 3 - 1;
    double tx = 0.5 * w + gx * 0.3 * w, ty = 0.5 * h + gy * 0.3 * h;
    const double tilt = (20.0 + 25.0 * ((k * 7) % count) / count) * M_PI / 180.0;
    const double direction = k * 137.508 * M_PI / 180.0;  // golden angle: no two alike
    const double roll = ((k % 5) - 2) * 6.0 * M_PI / 180.0;
    const Eigen::Vector3d axis(std::cos(direction), std::sin(direction), 0.0);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).matrix() *
                              Eigen::AngleAxisd(tilt, axis).matrix() * facing;
    double d = d_near + (d_far - d_near) * ((k * 11) % count) / count;

    bool fits = false;
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    for (int attempt = 0; attempt < 60 && !fits; ++attempt) {
      const Eigen::Vector2d xd = camera_.pixel_to_distorted(tx, ty);
      Eigen::Vector2d ray;
      if (!camera_.undistort(xd, xd, ray)) ray = xd;
      T.topLeftCorner<3, 3>() = R;
      T.topRightCorner<3, 1>() = d * Eigen::Vector3d(ray.x(), ray.y(), 1.0) - R * centre;
      // The whole outline of the paper, not just its corners: the lens bows the edges.
      fits = true;
      for (int e = 0; e <= 40 && fits; ++e) {
        const double a = e / 40.0;
        for (const Eigen::Vector2d& q :
             {Eigen::Vector2d(paper_.x + a * paper_.width, paper_.y),
              Eigen::Vector2d(paper_.x + a * paper_.width, paper_.y + paper_.height),
              Eigen::Vector2d(paper_.x, paper_.y + a * paper_.height),
              Eigen::Vector2d(paper_.x + paper_.width, paper_.y + a * paper_.height)}) {
          const Eigen::Vector3d p = R * Eigen::Vector3d(q.x(), q.y(), 0.0) + T.block<3, 1>(0, 3);
          const Eigen::Vector2d px = camera_.project(p);
          if (!(p.z() > 0) || px.x() < 6 || px.y() < 6 || px.x() > w - 7 || px.y() > h - 7) {
            fits = false;
            break;
          }
        }
      }
      if (!fits) {
        // Towards the centre and a little farther, until the board is all in view.
        tx += 0.08 * (0.5 * w - tx);
        ty += 0.08 * (0.5 * h - ty);
        d *= 1.03;
      }
    }
    if (!fits) throw std::logic_error("board_views: no pose keeps the board in the image");
    out.push_back(T);
  }
  return out;
}

}  // namespace ostd::calibration::testing
