#pragma once
// The geometry calibration of the paper's section 4.3: where the (virtual) eye is
// relative to the tracking camera (Eq. 6–7), and the scale between the eye's image and
// the microdisplay's (Eq. 8). Conventions: see transform.hpp (T_a_b maps b into a).
#include <Eigen/Core>

#include "daemon/model/camera.hpp"

namespace ostd::model {

// Eq. 6–7: T_eye_cam from one marker seen at the same moment by the eye (the paper's
// "virtual eye" camera behind the optics) and by the tracking camera.
//
// Derivation from Eq. 6, with our convention:
//   p_eye = T_eye_marker p_m   and   p_cam = T_cam_marker p_m
//   ⇒ p_m = T_cam_marker⁻¹ p_cam ⇒ p_eye = T_eye_marker T_cam_marker⁻¹ p_cam,
// so T_eye_cam = T_eye_marker · T_cam_marker⁻¹, i.e.
//   R_eye_cam = R_eye_marker R_cam_markerᵀ,   t_eye_cam = t_eye_marker − R_eye_cam t_cam_marker.
//
// How the paper's Eq. 7 relates: its third line of Eq. 6, P_e = R_{e←c}ᵀ (P_c − t_{e←c}),
// says that the pair it calls [R t]_{e←c} actually maps eye into camera coordinates
// (P_c = R_{e←c} P_e + t_{e←c}), i.e. it is our T_cam_eye = T_eye_cam⁻¹. Accordingly its
// Eq. 7 solves for the transpose, R_{e←c}ᵀ = R_{e←m} R_{c←m}⁻¹ (= our R_eye_cam), and for
// t_{e←c} = t_{c←m} − R_{e←c} t_{e←m} (= our t_cam_eye). The middle form it also prints,
// t_{c←m} − R_{e←m}⁻¹ R_{c←m} t_{e←m}, has the two rotations in the wrong order and equals
// the others only when they commute. Taking Eq. 7's pair and using it as eye←camera (as
// Eq. 9 does) would apply the inverse transform; this function returns the one Eq. 9 needs.
//
// Both inputs must be rigid (see is_rigid); throws ostd::Error otherwise.
Eigen::Matrix4d compute_T_eye_cam(const Eigen::Matrix4d& T_eye_marker,
                                  const Eigen::Matrix4d& T_cam_marker);

// The width in pixels of a marker edge from `a` to `b` (marker coordinates, mm) as a
// camera with these intrinsics at pose T_screen_marker images it: the W of Eq. 8. Ideal
// pinhole: the eye camera and the microdisplay are both modelled without distortion.
// Throws ostd::Error when an end of the edge is not in front of the camera.
double projected_edge_width(const Intrinsics& intrinsics, const Eigen::Matrix4d& T_screen_marker,
                            const Eigen::Vector3d& a, const Eigen::Vector3d& b);

// Eq. 8: scale factor = W_eu / W_ou (= Z2 / Z1), from the width of the same marker edge
// on the virtual-eye screen (w_eu) and on the OSTD screen (w_ou), both in pixels.
// Throws ostd::Error unless both widths are finite and > 0.
double scale_factor(double w_eu, double w_ou);

}  // namespace ostd::model
