#pragma once
// Synthetic views of a calibration board through a known camera, for tests that check a
// calibration recovers the truth. Rendered as the simulated headset camera renders its
// marker (daemon/capture/sim_scene.hpp): the board plane is cut into convex pieces of one
// grey level (squares, marker cells, strips of paper margin and background), every pixel
// whose four corner rays see one piece takes that piece's value exactly, and only the
// pixels across a boundary are supersampled, on a lattice of rays through the lens's
// distortion. Then defocus blur and sensor noise, and rounding to 8 bits, as a camera does.
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "daemon/calibration/camera_calibration.hpp"
#include "daemon/capture/sim_scene.hpp"

namespace ostd::calibration::testing {

struct TruthCamera {
  int width = 640, height = 480;
  model::Intrinsics K;
  model::Distortion dist;
};

// A webcam-like lens: fx ≠ fy (non-square pixels), the principal point off the image
// centre, barrel distortion of ≈ 7 % at the image corners and a little decentring, so
// that every one of the calibration's parameters has something to find.
TruthCamera webcam_truth();

struct ImagingOptions {
  double noise_sigma = 2.0;    // Gaussian sensor noise, grey levels of 255
  double blur_sigma_px = 0.7;  // Gaussian defocus, pixels
  uint64_t seed = 1;
};

class BoardRenderer {
 public:
  BoardRenderer(const TruthCamera& camera, const BoardSpec& board);

  // The 8-bit grey view with the board at T_cam_board (board frame → camera, mm).
  cv::Mat render(const Eigen::Matrix4d& T_cam_board, const ImagingOptions& options) const;

  // Where the truth camera images the board's corners (BoardSpec::corner_positions()).
  std::vector<cv::Point2f> project_corners(const Eigen::Matrix4d& T_cam_board) const;

  // `count` board poses that keep the whole printed board (paper margin included) inside
  // the image: at distances where the paper spans 75 % to 45 % of the image width, tilted
  // by 20–45° in changing directions, placed over a 3 × 3 grid of image positions so that
  // the corners also sample the strongly distorted edges. Deterministic in `count`.
  std::vector<Eigen::Matrix4d> poses(int count) const;

  // The board's printed extent in its own frame (mm): squares plus paper margin.
  cv::Rect2d paper() const { return paper_; }

 private:
  int32_t label(double x, double y) const;  // piece of the board plane at (x, y) mm

  TruthCamera truth_;
  BoardSpec board_;
  capture::SimCamera camera_;
  cv::Rect2d squares_;  // the squares' area, board frame
  cv::Rect2d paper_;    // squares plus white margin
  int squares_x_ = 0, squares_y_ = 0;
  std::vector<uint8_t> square_black_;  // per square, row-major from the board origin
  struct Marker {
    Eigen::Vector2d c0, ex, ey;  // corner 0 and the cell edge vectors along cols and rows
    int cells = 0;
    int first_label = 0;
  };
  std::vector<Marker> markers_;
  std::vector<int> square_marker_;            // marker index per square, −1 for none
  std::vector<float> value_;                  // grey level per label
  std::vector<Eigen::Vector2d> corner_rays_;  // (w+1)×(h+1) undistorted rays of pixel corners
  std::vector<uint8_t> ray_ok_;
};

}  // namespace ostd::calibration::testing
