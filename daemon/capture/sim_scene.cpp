#include "daemon/capture/sim_scene.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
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

// The piece of a ring around the rectangle |x| < hx, |y| < hy that holds (x, y), a point
// outside it: 3·row + col (see SimScene's labels). Points on the rectangle's side lines
// go outwards, as the test that sent them here does.
int32_t ring_piece(double x, double y, double hx, double hy) {
  const int32_t col = x <= -hx ? 0 : (x >= hx ? 2 : 1);
  const int32_t row = y <= -hy ? 0 : (y >= hy ? 2 : 1);
  return 3 * row + col;
}

// How many of the sorted edges e[0 .. n) (n >= 1) are <= v. A binary search whose steps
// are conditional moves: where a ray meets the plane is unpredictable, and mispredicted
// branches of std::upper_bound made the one-marker scene a quarter slower.
int32_t edges_at_or_below(const double* e, int32_t n, double v) {
  const double* base = e;
  while (n > 1) {
    const int32_t half = n / 2;
    base = base[half] <= v ? base + half : base;
    n -= half;
  }
  return static_cast<int32_t>(base - e) + (*base <= v ? 1 : 0);
}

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

namespace {

std::string marker_name(size_t index, int id) {
  return "layout marker " + std::to_string(index) + " (id " + std::to_string(id) + ")";
}

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// cos and sin of q quarter turns.
constexpr double kQuarterCos[4] = {1, 0, -1, 0};
constexpr double kQuarterSin[4] = {0, 1, 0, -1};

// Quarter turns (0..3) about z of a layout marker's T_case_marker, after checking that the
// marker lies in the case frame's plane z = 0: those are the layouts whose white squares
// are all axis-aligned rectangles of one plane, which the convex cutting relies on.
int quarter_turns(const config::LayoutMarker& m, size_t index) {
  const auto& T = m.T_case_marker;  // row-major
  const auto at = [&T](size_t r, size_t c) { return T[4 * r + c]; };
  const std::string name = "sim: " + marker_name(index, m.id);
  // Entries are written in case files with a few digits, or come from cos and sin: a
  // tolerance far below a pixel's footprint, far above rounding.
  constexpr double kTol = 1e-6;
  for (double v : T) {
    if (!std::isfinite(v)) throw Error(name + ": T_case_marker has a non-finite entry");
  }
  if (std::abs(at(3, 0)) > kTol || std::abs(at(3, 1)) > kTol || std::abs(at(3, 2)) > kTol ||
      std::abs(at(3, 3) - 1) > kTol) {
    throw Error(name + ": T_case_marker's last row must be 0 0 0 1");
  }
  if (std::abs(at(0, 2)) > kTol || std::abs(at(1, 2)) > kTol || std::abs(at(2, 0)) > kTol ||
      std::abs(at(2, 1)) > kTol || std::abs(at(2, 2) - 1) > kTol || std::abs(at(2, 3)) > kTol) {
    throw Error(name + " is not in the case frame's plane z = 0 (its z axis is (" + fmt(at(0, 2)) +
                ", " + fmt(at(1, 2)) + ", " + fmt(at(2, 2)) +
                "), its centre at z = " + fmt(at(2, 3)) +
                " mm); the simulated camera renders planar layouts only: expected every "
                "marker's z axis along the case's +z and its centre at z = 0");
  }
  const double deg = std::atan2(at(1, 0), at(0, 0)) * 180.0 / std::numbers::pi;
  const int q = static_cast<int>(std::lround(deg / 90.0)) & 3;
  if (std::abs(at(0, 0) - kQuarterCos[q]) > kTol || std::abs(at(1, 0) - kQuarterSin[q]) > kTol ||
      std::abs(at(0, 1) + kQuarterSin[q]) > kTol || std::abs(at(1, 1) - kQuarterCos[q]) > kTol) {
    const double c0 = at(0, 0), s0 = at(1, 0), s1 = -at(0, 1), c1 = at(1, 1);
    if (std::abs(c0 - c1) > kTol || std::abs(s0 - s1) > kTol ||
        std::abs(c0 * c0 + s0 * s0 - 1) > kTol) {
      throw Error(name + ": the rotation part of T_case_marker is not a rotation");
    }
    throw Error(name + " is turned " + fmt(deg) +
                "° about z; the simulated camera renders turns by a multiple of 90° only "
                "(0, 90, 180 or 270)");
  }
  return q;
}

}  // namespace

SimScene::SimScene(int width, int height, const config::SimConfig& sim,
                   const config::TrackingConfig& tracking,
                   const std::vector<config::LayoutMarker>& layout, Backing backing)
    : width_(width), height_(height), camera_(SimCamera::from(sim)), exposure_(sim.exposure) {
  if (width <= 0 || height <= 0) {
    throw Error("sim: image size " + std::to_string(width) + "x" + std::to_string(height) +
                " must be positive");
  }
  if (!(camera_.fx > 0) || !(camera_.fy > 0)) {
    throw Error("sim: intrinsics fx and fy must be positive (order fx, skew, cx, fy, cy)");
  }
  const cv::Ptr<cv::aruco::Dictionary> dict =
      cv::aruco::getPredefinedDictionary(aruco_dictionary_id(tracking.dictionary));
  const int dict_size = dict->bytesList.rows;
  const std::string dict_ids =
      " is not in " + tracking.dictionary + " (ids 0.." + std::to_string(dict_size - 1) + ")";

  // Without a layout, the one marker is a layout of one at the plane's origin: the same
  // pieces as before layouts existed, so the same frames.
  std::vector<config::LayoutMarker> markers = layout;
  if (layout.empty()) {
    if (!(tracking.marker_size_mm > 0)) {
      throw Error("sim: tracking.marker_size_mm must be positive");
    }
    if (tracking.marker_ids.empty()) throw Error("sim: tracking.marker_ids is empty");
    const int id = tracking.marker_ids.front();
    if (id < 0 || id >= dict_size) throw Error("sim: marker id " + std::to_string(id) + dict_ids);
    markers.push_back(
        {id, tracking.marker_size_mm, {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}});
  }

  double plate_x0 = 0, plate_x1 = 0, plate_y0 = 0, plate_y1 = 0;
  // One pixel per cell: bits plus the one-cell black border, row 0 at the marker's top.
  const int marker_cells = dict->markerSize + 2;
  std::vector<cv::Mat> bits(markers.size());
  for (size_t i = 0; i < markers.size(); ++i) {
    const config::LayoutMarker& m = markers[i];
    if (!(m.size_mm > 0) || !std::isfinite(m.size_mm)) {
      throw Error("sim: " + marker_name(i, m.id) + ": size_mm " + fmt(m.size_mm) +
                  " must be positive and finite");
    }
    if (m.id < 0 || m.id >= dict_size) throw Error("sim: " + marker_name(i, m.id) + dict_ids);
    for (size_t j = 0; j < i; ++j) {
      if (markers[j].id == m.id) {
        throw Error("sim: " + marker_name(i, m.id) + " repeats the id of " +
                    marker_name(j, markers[j].id) + "; every marker of a layout needs its own id");
      }
    }
    Square sq;
    // T_case_marker's rotation is Rz(q·90°); the marker coordinates of a plane offset are
    // its transpose times the offset.
    const int q = quarter_turns(m, i);
    sq.rxx = kQuarterCos[q];
    sq.rxy = kQuarterSin[q];
    sq.ryx = -kQuarterSin[q];
    sq.ryy = kQuarterCos[q];
    sq.cx = m.T_case_marker[3];
    sq.cy = m.T_case_marker[7];
    sq.cells = marker_cells;
    sq.cell = m.size_mm / marker_cells;
    sq.half = 0.5 * m.size_mm;
    const double white_half = sq.half + kQuietCells * sq.cell;
    sq.x0 = sq.cx - white_half;
    sq.x1 = sq.cx + white_half;
    sq.y0 = sq.cy - white_half;
    sq.y1 = sq.cy + white_half;
    // Each marker's own plate (or card); the scene's plate is their bounding box.
    const bool card = backing == Backing::kCard;
    const double hx = card ? white_half + sq.cell : kPlateHalfX * m.size_mm;
    const double hy = card ? white_half + sq.cell : kPlateHalfY * m.size_mm;
    const double px0 = sq.cx - hx, px1 = sq.cx + hx;
    const double py0 = sq.cy - hy, py1 = sq.cy + hy;
    plate_x0 = i == 0 ? px0 : std::min(plate_x0, px0);
    plate_x1 = i == 0 ? px1 : std::max(plate_x1, px1);
    plate_y0 = i == 0 ? py0 : std::min(plate_y0, py0);
    plate_y1 = i == 0 ? py1 : std::max(plate_y1, py1);
    // Overlapping squares would make a grid rectangle belong to two of them. Touching is
    // fine (markers of a board share their quiet zones' edges); a relative tolerance lets
    // edges that meet up to rounding count as touching.
    const double tol = 1e-9 * (std::abs(sq.cx) + std::abs(sq.cy) + m.size_mm);
    for (size_t j = 0; j < squares_.size(); ++j) {
      const Square& o = squares_[j];
      if (sq.x0 < o.x1 - tol && o.x0 < sq.x1 - tol && sq.y0 < o.y1 - tol && o.y0 < sq.y1 - tol) {
        throw Error("sim: the white square of " + marker_name(i, m.id) + " overlaps that of " +
                    marker_name(j, markers[j].id) +
                    "; expected each marker with its quiet zone of " + std::to_string(kQuietCells) +
                    " cells clear of the others");
      }
    }
    squares_.push_back(sq);
    cv::aruco::drawMarker(dict, m.id, marker_cells, bits[i], 1);
  }

  // The grid: every white square is a union of its rectangles, and so is what is left of
  // the plate.
  for (const Square& sq : squares_) {
    grid_x_.insert(grid_x_.end(), {sq.x0, sq.x1});
    grid_y_.insert(grid_y_.end(), {sq.y0, sq.y1});
  }
  grid_x_.insert(grid_x_.end(), {plate_x0, plate_x1});
  grid_y_.insert(grid_y_.end(), {plate_y0, plate_y1});
  plate_cx_ = 0.5 * (plate_x0 + plate_x1);
  plate_cy_ = 0.5 * (plate_y0 + plate_y1);
  plate_hx_ = 0.5 * (plate_x1 - plate_x0);
  plate_hy_ = 0.5 * (plate_y1 - plate_y0);
  for (std::vector<double>* edges : {&grid_x_, &grid_y_}) {
    std::sort(edges->begin(), edges->end());
    edges->erase(std::unique(edges->begin(), edges->end()), edges->end());
  }
  grid_nx_ = static_cast<int32_t>(grid_x_.size() - 1);
  grid_ny_ = static_cast<int32_t>(grid_y_.size() - 1);
  const int32_t ny = grid_ny_;
  grid_.assign(static_cast<size_t>(grid_nx_) * ny, 0);
  // Each plate rectangle is a piece of its own, labelled kFirstPlate + its index, which
  // is what lets render() tell a pixel that only crosses plate boundaries (one_grey).
  for (int32_t iy = 0; iy < ny; ++iy) {
    const double my = 0.5 * (grid_y_[iy] + grid_y_[iy + 1]);
    for (int32_t ix = 0; ix < grid_nx_; ++ix) {
      const double mx = 0.5 * (grid_x_[ix] + grid_x_[ix + 1]);
      const int32_t cell = iy * grid_nx_ + ix;
      grid_[cell] = kFirstPlate + cell;
      for (size_t j = 0; j < squares_.size(); ++j) {
        const Square& sq = squares_[j];
        if (sq.x0 < mx && mx < sq.x1 && sq.y0 < my && my < sq.y1) {
          grid_[cell] = -1 - static_cast<int32_t>(j);
          break;
        }
      }
    }
  }
  const auto level = [this](double g) { return static_cast<float>(255.0 * exposure_ * g); };
  label_value_.assign(kFirstPlate, level(kBackground));
  label_value_.resize(label_value_.size() + static_cast<size_t>(grid_nx_) * ny, level(kPlate));
  plate_end_ = static_cast<int32_t>(label_value_.size());
  // A marker's cells are merged as the plate's rectangles cannot be (one_grey needs
  // them apart): a run of one colour along a row is one piece, and so is a stack of runs
  // of one colour and the same columns. Both are rectangles, so convex, and a boundary
  // between two cells of one colour is not supersampled for nothing.
  struct Run {
    int first, last;  // columns [first, last)
    bool white;
    int32_t label;
  };
  std::vector<Run> runs, above;
  for (size_t i = 0; i < squares_.size(); ++i) {
    Square& sq = squares_[i];
    sq.ring = static_cast<int32_t>(label_value_.size());
    label_value_.resize(label_value_.size() + 9, level(kWhite));  // the quiet zone's ring
    sq.first_cell = static_cast<int32_t>(cell_label_.size());
    cell_label_.resize(cell_label_.size() + static_cast<size_t>(sq.cells) * sq.cells);
    above.clear();
    for (int row = 0; row < sq.cells; ++row) {
      runs.clear();
      for (int col = 0; col < sq.cells; ++col) {
        const bool white = bits[i].at<uint8_t>(row, col) > 127;
        if (!runs.empty() && runs.back().white == white) {
          ++runs.back().last;
        } else {
          runs.push_back({col, col + 1, white, -1});
        }
      }
      for (Run& r : runs) {
        for (const Run& a : above) {
          if (a.first == r.first && a.last == r.last && a.white == r.white) r.label = a.label;
        }
        if (r.label < 0) {
          r.label = static_cast<int32_t>(label_value_.size());
          label_value_.push_back(level(r.white ? kWhite : kBlack));
        }
        for (int col = r.first; col < r.last; ++col) {
          cell_label_[sq.first_cell + row * sq.cells + col] = r.label;
        }
      }
      std::swap(runs, above);
    }
  }
  invalid_label_ = static_cast<int32_t>(label_value_.size());
  label_value_.push_back(level(kBackground));
  ring_of_.assign(label_value_.size(), -1);
  for (int32_t k = 0; k < 9; ++k) ring_of_[kBgRing + k] = kBgRing;
  for (const Square& sq : squares_) {
    for (int32_t k = 0; k < 9; ++k) ring_of_[sq.ring + k] = sq.ring;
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
  const double px = mx - plate_cx_, py = my - plate_cy_;
  if (std::abs(px) >= plate_hx_ || std::abs(py) >= plate_hy_) {
    return kBgRing + ring_piece(px, py, plate_hx_, plate_hy_);
  }
  // The grid rectangle [grid_x_[ix], grid_x_[ix + 1]) × [grid_y_[iy], grid_y_[iy + 1]);
  // the plate's own edges are left out of the search, the point being inside them.
  const int32_t ix = edges_at_or_below(grid_x_.data() + 1, grid_nx_ - 1, mx);
  const int32_t iy = edges_at_or_below(grid_y_.data() + 1, grid_ny_ - 1, my);
  const int32_t g = grid_[iy * grid_nx_ + ix];
  if (g >= 0) return g;
  const Square& sq = squares_[-1 - g];
  const double dx = mx - sq.cx, dy = my - sq.cy;
  const double lx = sq.rxx * dx + sq.rxy * dy, ly = sq.ryx * dx + sq.ryy * dy;
  const double ax = std::abs(lx), ay = std::abs(ly);
  if (ax >= sq.half || ay >= sq.half) return sq.ring + ring_piece(lx, ly, sq.half, sq.half);
  // Marker cells: column from the left edge, row from the top edge (y is up).
  const int last = sq.cells - 1;
  const int col = std::min(last, static_cast<int>((lx + sq.half) / sq.cell));
  const int row = std::min(last, static_cast<int>((sq.half - ly) / sq.cell));
  return cell_label_[sq.first_cell + row * sq.cells + col];
}

bool SimScene::one_grey(int32_t a, int32_t b, int32_t c, int32_t d) const {
  const int32_t ring = ring_of_[a];
  if (ring >= 0) {
    if (ring_of_[b] != ring || ring_of_[c] != ring || ring_of_[d] != ring) return false;
    int32_t col0 = 2, col1 = 0, row0 = 2, row1 = 0;
    for (int32_t l : {a, b, c, d}) {
      const int32_t k = l - ring, col = k % 3, row = k / 3;
      col0 = std::min(col0, col);
      col1 = std::max(col1, col);
      row0 = std::min(row0, row);
      row1 = std::max(row1, row);
    }
    // Without the middle, the block of the 3 × 3 split is one rectangle of the ring.
    return !(col0 <= 1 && 1 <= col1 && row0 <= 1 && 1 <= row1);
  }
  const auto plate = [this](int32_t l) { return l >= kFirstPlate && l < plate_end_; };
  if (!plate(a) || !plate(b) || !plate(c) || !plate(d)) return false;
  // The grid rectangles of the corners span a block of the grid; if all of it is plate,
  // it is one plate rectangle holding the pixel's footprint.
  int32_t ix0 = grid_nx_, ix1 = -1, iy0 = INT32_MAX, iy1 = -1;
  for (int32_t l : {a, b, c, d}) {
    const int32_t cell = l - kFirstPlate, ix = cell % grid_nx_, iy = cell / grid_nx_;
    ix0 = std::min(ix0, ix);
    ix1 = std::max(ix1, ix);
    iy0 = std::min(iy0, iy);
    iy1 = std::max(iy1, iy);
  }
  for (int32_t iy = iy0; iy <= iy1; ++iy) {
    for (int32_t ix = ix0; ix <= ix1; ++ix) {
      if (grid_[iy * grid_nx_ + ix] < 0) return false;
    }
  }
  return true;
}

void SimScene::render(const Eigen::Matrix4d& T_cam_plane, cv::Mat& out) {
  out.create(height_, width_, CV_32FC1);
  supersampled_ = 0;

  // A scene-plane point (mx, my, 0) lands on the normalised ray H·(mx, my, 1) with
  // H = [r1 r2 t]; its inverse G takes a ray back to the plane, and the third component
  // of G·(x, y, 1) is 1/depth, positive when the plane is in front of the camera.
  Eigen::Matrix3d H;
  H.col(0) = T_cam_plane.block<3, 1>(0, 0);
  H.col(1) = T_cam_plane.block<3, 1>(0, 1);
  H.col(2) = T_cam_plane.block<3, 1>(0, 3);
  // det H is the plane's distance from the camera centre: zero when seen edge-on.
  if (!(std::abs(H.determinant()) > 1e-9)) {
    out.setTo(label_value_[invalid_label_]);
    return;
  }
  render_pixels(H.inverse(), out, false, 0, 0, width_, height_);
}

void SimScene::render_over(const Eigen::Matrix4d& T_cam_plane, cv::Mat& out) {
  supersampled_ = 0;
  Eigen::Matrix3d H;
  H.col(0) = T_cam_plane.block<3, 1>(0, 0);
  H.col(1) = T_cam_plane.block<3, 1>(0, 1);
  H.col(2) = T_cam_plane.block<3, 1>(0, 3);
  if (!(std::abs(H.determinant()) > 1e-9)) return;  // edge-on: nothing of it is seen
  // The plate's corners as the camera sees them bound the pixels to look at; a few pixels
  // more hold what the lens's distortion bows its edges out by. A plate reaching behind
  // the camera may cover anything.
  int u0 = 0, v0 = 0, u1 = width_, v1 = height_;
  bool bounded = true;
  double lo_u = 1e300, lo_v = 1e300, hi_u = -1e300, hi_v = -1e300;
  for (const double x : {plate_cx_ - plate_hx_, plate_cx_ + plate_hx_}) {
    for (const double y : {plate_cy_ - plate_hy_, plate_cy_ + plate_hy_}) {
      const Eigen::Vector3d p = H * Eigen::Vector3d(x, y, 1);
      if (!(p.z() > 1e-6)) {
        bounded = false;
        continue;
      }
      const Eigen::Vector2d px = camera_.project(p);
      lo_u = std::min(lo_u, px.x());
      hi_u = std::max(hi_u, px.x());
      lo_v = std::min(lo_v, px.y());
      hi_v = std::max(hi_v, px.y());
    }
  }
  if (bounded) {
    constexpr double kMarginPx = 4;
    if (hi_u < -kMarginPx || hi_v < -kMarginPx || lo_u > width_ + kMarginPx ||
        lo_v > height_ + kMarginPx) {
      return;  // wholly out of view
    }
    u0 = std::clamp(static_cast<int>(std::floor(lo_u - kMarginPx)), 0, width_);
    v0 = std::clamp(static_cast<int>(std::floor(lo_v - kMarginPx)), 0, height_);
    u1 = std::clamp(static_cast<int>(std::ceil(hi_u + kMarginPx)) + 1, 0, width_);
    v1 = std::clamp(static_cast<int>(std::ceil(hi_v + kMarginPx)) + 1, 0, height_);
  }
  render_pixels(H.inverse(), out, true, u0, v0, u1, v1);
}

void SimScene::render_pixels(const Eigen::Matrix3d& G, cv::Mat& out, bool over, int u0, int v0,
                             int u1, int v1) {
  const int cw = width_ + 1;
  if (!over) {
    for (size_t k = 0; k < corner_rays_.size(); ++k) {
      corner_labels_[k] =
          ray_ok_[k] ? label(G, corner_rays_[k].x(), corner_rays_[k].y()) : invalid_label_;
    }
  } else {
    for (int v = v0; v <= v1; ++v) {
      for (int u = u0; u <= u1; ++u) {
        const size_t k = static_cast<size_t>(v) * cw + u;
        corner_labels_[k] =
            ray_ok_[k] ? label(G, corner_rays_[k].x(), corner_rays_[k].y()) : invalid_label_;
      }
    }
  }

  const double inv_n2 = 1.0 / static_cast<double>(subsamples_.size());
  const bool distorted = camera_.distorted();
  const DistortionStep newton(camera_);
  for (int v = v0; v < v1; ++v) {
    float* row = out.ptr<float>(v);
    const int32_t* top = &corner_labels_[static_cast<size_t>(v) * cw];
    const int32_t* bottom = top + cw;
    for (int u = u0; u < u1; ++u) {
      const int32_t a = top[u];
      if ((a == top[u + 1] && a == bottom[u] && a == bottom[u + 1]) ||
          one_grey(a, top[u + 1], bottom[u], bottom[u + 1])) {
        if (!over || !is_background(a)) row[u] = label_value_[a];
        continue;
      }
      ++supersampled_;
      const float below = row[u];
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
              sum += over ? below : label_value_[invalid_label_];
              continue;
            }
            x = ray.x();
            y = ray.y();
          }
        }
        const int32_t l = label(G, x, y);
        sum += over && is_background(l) ? below : label_value_[l];
      }
      row[u] = static_cast<float>(sum * inv_n2);
    }
  }
}

}  // namespace ostd::capture
