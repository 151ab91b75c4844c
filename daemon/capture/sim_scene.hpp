#pragma once
// The simulated headset camera's optics and scene, kept apart from the frame source so
// that tests can render single poses. The scene is planar: an ArUco marker with a white
// quiet zone, on a light plate the colour of the RP jaw model, all in the marker's plane,
// in front of a darker background. The plane is cut into convex pieces (rectangles,
// strips and half-planes in marker coordinates) of one grey level each, which is what
// lets the renderer decide exactly which pixels need supersampling (see render()).
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "daemon/config/config.hpp"

namespace ostd::capture {

// Pinhole camera with OpenCV's five-coefficient distortion: a camera-frame point (X, Y, Z)
// goes to x = X/Z, y = Y/Z, is distorted to (xd, yd) by k1 k2 p1 p2 k3, then
// u = fx·xd + skew·yd + cx, v = fy·yd + cy. Pixel (0, 0) is the centre of the top-left
// pixel, as in OpenCV. Note that cv::projectPoints and cv::solvePnP ignore the skew term.
struct SimCamera {
  double fx = 0, skew = 0, cx = 0, fy = 0, cy = 0;
  std::array<double, 5> dist{};  // k1 k2 p1 p2 k3

  static SimCamera from(const config::SimConfig& sim);
  bool distorted() const;
  // Normalised undistorted (x, y) → distorted normalised (xd, yd).
  Eigen::Vector2d distort(const Eigen::Vector2d& xy) const;
  // Camera-frame point (Z > 0) → pixel.
  Eigen::Vector2d project(const Eigen::Vector3d& p_cam) const;
  // Pixel → distorted normalised coordinates (inverts the linear part only).
  Eigen::Vector2d pixel_to_distorted(double u, double v) const;
  // Solves distort(xy) = xd by damped Newton from `guess`; false if it does not converge
  // (past the fold of a strongly distorting lens), leaving `xy` unspecified.
  bool undistort(const Eigen::Vector2d& xd, const Eigen::Vector2d& guess,
                 Eigen::Vector2d& xy) const;
};

class SimScene {
 public:
  // Sub-samples on a pixel that straddles a region boundary: a Fibonacci lattice of
  // kSubsamples points with generator kLatticeStep (consecutive Fibonacci numbers).
  static constexpr int kSubsamples = 89;
  static constexpr int kLatticeStep = 55;

  // Throws ostd::Error for an unknown dictionary, a marker id outside it, or a
  // non-positive image size, focal length or marker size.
  SimScene(int width, int height, const config::SimConfig& sim,
           const config::TrackingConfig& tracking);

  // Renders the radiance seen with the marker at T_cam_marker (mm) into `out`
  // (CV_32FC1, width × height, grey levels 0..255 times sim.exposure, not clamped).
  // A pixel whose four corners see the same piece of the scene is filled with that
  // piece's value: the piece is convex and the pixel's footprint on the plane is the
  // convex image of the pixel square (a lens's distortion bows its sides by < 1e-3 px),
  // so the box average is exact. Only pixels across a boundary are supersampled: sample
  // k of N = kSubsamples sits at ((k + 0.5)/N, ((k·kLatticeStep mod N) + 0.5)/N) − 0.5
  // from the pixel centre. Both coordinates run through all N values (k + 0.5)/N, so the
  // pattern is centred on the pixel (no half-pixel bias) and puts an edge along a pixel
  // axis within 1/(2N) px; unlike an n × n grid, the lattice has no rows of points along
  // near-axis directions, so slightly slanted edges come out as well (~0.01 px).
  void render(const Eigen::Matrix4d& T_cam_marker, cv::Mat& out);

  int width() const { return width_; }
  int height() const { return height_; }
  const SimCamera& camera() const { return camera_; }
  // Pixels the last render() supersampled (for the speed budget and its tests).
  int supersampled_pixels() const { return supersampled_; }

  // Grey levels (0..1 of full scale, before exposure) of the scene's materials.
  static constexpr double kBackground = 0.22;
  static constexpr double kPlate = 0.70;
  static constexpr double kWhite = 0.93;
  static constexpr double kBlack = 0.06;

 private:
  // Labels of the scene's convex pieces: four background half-planes and strips around
  // the plate, four strips of plate around the white square, four strips of quiet zone
  // around the marker, then the marker's cells row by row, then rays that miss the plane.
  enum : int32_t {
    kBgTop,
    kBgBottom,
    kBgLeft,
    kBgRight,
    kPlateTop,
    kPlateBottom,
    kPlateLeft,
    kPlateRight,
    kQuietTop,
    kQuietBottom,
    kQuietLeft,
    kQuietRight,
    kFirstCell
  };
  int32_t label(const Eigen::Matrix3d& G, double x, double y) const;

  int width_ = 0, height_ = 0;
  SimCamera camera_;
  double exposure_ = 1.0;
  // Scene layout in marker coordinates (mm): cell side, half-sides of the marker and of
  // the white square (marker plus quiet zone), half-extents of the plate.
  double cell_ = 0, marker_half_ = 0, white_half_ = 0, plate_half_x_ = 0, plate_half_y_ = 0;
  int marker_cells_ = 0;            // cells across the marker: bits plus black border
  int32_t invalid_label_ = 0;       // rays that meet the plane behind the camera
  std::vector<float> label_value_;  // grey level per label, exposure applied
  // Undistorted normalised rays through the pixel corners (u − 0.5, v − 0.5),
  // (width+1) × (height+1), computed once; ray_ok_ is false where inversion failed.
  std::vector<Eigen::Vector2d> corner_rays_;
  std::vector<uint8_t> ray_ok_;
  std::vector<int32_t> corner_labels_;  // per render, same layout as corner_rays_
  struct Subsample {
    double fx, fy;              // offset from the pixel's top-left corner, in pixels
    double w00, w10, w01, w11;  // bilinear weights of the four corner rays
  };
  std::vector<Subsample> subsamples_;
  int supersampled_ = 0;
};

}  // namespace ostd::capture
