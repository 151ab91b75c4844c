#pragma once
// The simulated headset camera's optics and scene, kept apart from the frame source so
// that tests can render single poses. The scene is planar: one ArUco marker, or a rigid
// layout of several in one plane, each with a white quiet zone, on a light plate the
// colour of the RP jaw model, in front of a darker background. The plane is cut into
// convex pieces (rectangles, strips and half-planes in the plane's coordinates) of one
// grey level each, which is what lets the renderer decide exactly which pixels need
// supersampling (see render()).
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "daemon/config/case.hpp"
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
  // What the markers are printed on: the jaw model's plate, which reaches well beyond
  // them, or a card just larger than their quiet zones (one cell more on every side), as
  // on the handpiece.
  enum class Backing { kPlate, kCard };

  // Sub-samples on a pixel that straddles a region boundary: a Fibonacci lattice of
  // kSubsamples points with generator kLatticeStep (consecutive Fibonacci numbers).
  static constexpr int kSubsamples = 89;
  static constexpr int kLatticeStep = 55;

  // Without a layout the scene is marker tracking.marker_ids.front() of side
  // tracking.marker_size_mm, and the scene plane is that marker's frame. With one, it is
  // every marker of `layout` at its T_case_marker, and the scene plane is the case frame:
  // the markers must lie in its plane z = 0, turned about z by a multiple of 90°, with
  // white squares that do not overlap and distinct ids (tracking.marker_ids and
  // marker_size_mm are then not used). The plate is the bounding box of the plates each
  // marker would have alone, so it keeps one marker's margins around every marker.
  // Throws ostd::Error for an unknown dictionary, a marker id outside it, a non-positive
  // image size, focal length or marker size, or a layout marker it cannot render (the
  // message names the marker by index and id).
  SimScene(int width, int height, const config::SimConfig& sim,
           const config::TrackingConfig& tracking,
           const std::vector<config::LayoutMarker>& layout = {}, Backing backing = Backing::kPlate);

  // Renders the radiance seen with the scene plane at T_cam_plane (mm) into `out`: the
  // marker's pose T_cam_marker without a layout, the case frame's T_cam_case with one
  // (CV_32FC1, width × height, grey levels 0..255 times sim.exposure, not clamped).
  // A pixel whose four corners see the same piece of the scene is filled with that
  // piece's value: the piece is convex and the pixel's footprint on the plane is the
  // convex image of the pixel square (a lens's distortion bows its sides by < 1e-3 px),
  // so the box average is exact. So is a pixel whose corners see pieces of one grey that,
  // with those between them, make up a rectangle of that grey (plate rectangles of the
  // grid, or pieces of one ring): it is convex too. Only pixels across a boundary between
  // grey levels are supersampled: sample k of N = kSubsamples sits at
  // ((k + 0.5)/N, ((k·kLatticeStep mod N) + 0.5)/N) − 0.5 from the pixel centre. Both coordinates
  // run through all N values (k + 0.5)/N, so the pattern is centred on the pixel (no half-pixel
  // bias) and puts an edge along a pixel axis within 1/(2N) px; unlike an n × n grid, the lattice
  // has no rows of points along near-axis directions, so slightly slanted edges come out as well
  // (~0.01 px).
  void render(const Eigen::Matrix4d& T_cam_plane, cv::Mat& out);
  // Renders the scene plane at T_cam_plane over what `out` (CV_32FC1, width × height)
  // already holds, its background transparent: the scene in front of another (the tool
  // before the jaw). A pixel the plane covers wholly takes its value exactly as render()
  // gives it; one on the plane's outline mixes the plane's samples with the pixel's value
  // below, weighted by how many of the samples fall on the plane. Only the pixels within
  // a few of the plate's outline as projected are looked at.
  void render_over(const Eigen::Matrix4d& T_cam_plane, cv::Mat& out);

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
  // Labels of the scene's convex pieces: the background's ring around the plate, then
  // the plate's rectangles (see grid_, one label each), then per white square its quiet
  // zone's ring around the marker and the marker's cells (merged, see cell_label_), then
  // rays that miss the plane. A ring is what surrounds a rectangle, cut by the lines of
  // the rectangle's sides into 8 pieces: label ring + 3·row + col, row and col 0, 1, 2
  // below, beside and above, left, beside and right of it; ring + 4 is the rectangle.
  enum : int32_t { kBgRing = 0, kFirstPlate = 9 };
  // One marker with its quiet zone, in scene-plane coordinates (mm).
  struct Square {
    double cx = 0, cy = 0;  // marker centre
    // Plane → marker coordinates: (lx, ly) = (rxx·dx + rxy·dy, ryx·dx + ryy·dy) from the
    // centre; entries 0 and ±1, so exact, and no branch on the marker's turn.
    double rxx = 1, rxy = 0, ryx = 0, ryy = 1;
    double cell = 0, half = 0;              // cell side; half-side of the marker
    double x0 = 0, x1 = 0, y0 = 0, y1 = 0;  // the white square's edges, as in grid_x_/grid_y_
    int cells = 0;                          // cells across the marker: bits plus black border
    int32_t ring = 0;                       // first label of its quiet zone's ring
    int32_t first_cell = 0;  // cell_label_[first_cell + row · cells + col], row 0 at the top
  };
  int32_t label(const Eigen::Matrix3d& G, double x, double y) const;
  // True when four corner labels, not all the same, are plate rectangles whose block of
  // the grid is all plate, or pieces of one ring whose block leaves out its middle: the
  // pixel then lies in that rectangle, of one grey, and needs no supersampling.
  bool one_grey(int32_t a, int32_t b, int32_t c, int32_t d) const;
  // render() and render_over(): `over` leaves the background's pixels (and samples) as
  // `out` holds them, within the pixels [u0, u1) × [v0, v1).
  void render_pixels(const Eigen::Matrix3d& G, cv::Mat& out, bool over, int u0, int v0, int u1,
                     int v1);
  bool is_background(int32_t label) const { return label < kFirstPlate || label == invalid_label_; }

  int width_ = 0, height_ = 0;
  SimCamera camera_;
  double exposure_ = 1.0;
  std::vector<Square> squares_;
  // The plate's centre and half-extents, tested as |m − c| >= h: the one-marker scene's
  // test before layouts existed, so that its pixels on the plate's edge come out the same.
  double plate_cx_ = 0, plate_cy_ = 0, plate_hx_ = 0, plate_hy_ = 0;
  // The plate cut by the lines through every white square's edges: sorted distinct x and
  // y edges (the plate's own first and last), and per grid rectangle, row by row from
  // the lowest y, its plate label kFirstPlate + its index, or -1 - the index of the white
  // square it lies in. A point's rectangle is found by binary search on each axis.
  std::vector<double> grid_x_, grid_y_;
  std::vector<int32_t> grid_;
  int32_t grid_nx_ = 0, grid_ny_ = 0;  // rectangles across and up the grid
  int32_t plate_end_ = 0;              // plate labels are kFirstPlate .. plate_end_ - 1
  int32_t invalid_label_ = 0;          // rays that meet the plane behind the camera
  std::vector<float> label_value_;     // grey level per label, exposure applied
  // Per marker cell, the label of the one-colour rectangle of cells it belongs to.
  std::vector<int32_t> cell_label_;
  std::vector<int32_t> ring_of_;  // per label, the first label of its ring, or -1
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
