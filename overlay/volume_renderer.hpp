#pragma once
// The scan (CT, CBCT, MR) in the overlay: GL ES 3.0 ray casting through a 3-D texture,
// composited with the case's meshes. The renderer draws the opaque meshes' depth first;
// the rays stop there, so the bone does not cover the implant in front of it and the canal
// behind a surface stays hidden. It knows nothing of DICOM or NIfTI: it gets a grid of
// values and where the grid sits in the case frame.
#include <array>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace ostd::overlay {

// The grid as the renderer takes it: values (HU for CT) i fastest, and its placement.
struct VolumeImage {
  int nx = 0, ny = 0, nz = 0;
  std::vector<float> values;
  // Voxel centre (i, j, k) → case (marker) frame, millimetres.
  Eigen::Matrix4d T_marker_voxel = Eigen::Matrix4d::Identity();
};

// Colour and opacity against value: control points (value, r, g, b, a) in increasing value,
// linear in between, the end values held beyond them. Opacity is per millimetre of ray
// (it is corrected for the step actually taken).
struct TransferFunction {
  std::string name;
  struct Point {
    float value;
    std::array<float, 4> rgba;
  };
  std::vector<Point> points;
  // Boundaries: samples where the value changes faster than this, per millimetre, get no
  // opacity (0: none are suppressed). Between air and bone every value in between occurs
  // in the blur of the edge; a band of soft tissue (the canal) would light up all along the
  // bone's surface without this. The canal's inside is flat; its edges fade.
  float max_gradient_per_mm = 0;
};
// The presets, over Hounsfield units: "bone" (cortical and cancellous bone, ivory),
// "soft-tissue" (soft tissue faint, bone behind it), "canal" (the bone nearly clear, the
// soft tissue inside it — the nerve canal of a jaw — in yellow). Throws ostd::Error listing
// them for another name. "canal" suppresses boundaries steeper than 800 HU/mm.
TransferFunction transfer_preset(const std::string& name);

struct VolumeRenderOptions {
  TransferFunction transfer = transfer_preset("bone");
  // Window and level, HU: the transfer function's values are stretched so that its
  // [first, last] control point spans [level − window/2, level + window/2]. 0: as given.
  float window = 0, level = 0;
  float step_voxels = 0.5;  // the ray's step, in voxels of the finest axis
  // The rays are cast for this share of the display's pixels along each axis (0.25 to 1),
  // and their picture scaled up over the meshes: the cost falls with its square.
  float resolution_scale = 1.0;
  bool shading = true;
  // A plane that cuts the volume away (e.g. along the planned implant's axis), in the case
  // frame: points p with n·p + d > 0 are not drawn. n = 0: no plane.
  Eigen::Vector4d clip_plane = Eigen::Vector4d(0, 0, 0, -1);
};

class VolumeRenderer {
 public:
  // Uploads the volume into a 3-D texture (needs the GL ES 3 context current). Throws
  // ostd::Error when it is larger than the GPU's 3-D texture size, empty, or not finite.
  VolumeRenderer(const VolumeImage& volume, const VolumeRenderOptions& options);
  ~VolumeRenderer();
  VolumeRenderer(const VolumeRenderer&) = delete;
  VolumeRenderer& operator=(const VolumeRenderer&) = delete;

  // Casts the rays into the bound framebuffer, blending over what is there. `depth_texture`
  // holds the opaque meshes' window depth at the viewport's size (1 where there is none);
  // `clip_from_marker` is the meshes' clip matrix, `eye_marker` the eye in the case frame
  // (homogeneous; w = 0 for an affine projection).
  void draw(const Eigen::Matrix4d& clip_from_marker, const Eigen::Vector4d& eye_marker,
            unsigned depth_texture, int width, int height, float brightness);

  // The volume's bounding box corners in the case frame, for the renderer's depth range.
  const std::array<Eigen::Vector3d, 8>& corners() const;
  void set_step_voxels(float step);
  float step_voxels() const;
  void set_resolution_scale(float scale);
  float resolution_scale() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ostd::overlay
