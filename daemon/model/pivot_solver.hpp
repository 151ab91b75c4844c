#pragma once
// Pivot calibration of a tracked handpiece: the bur's tip held still in a divot while the
// handpiece is swung about it. In every frame i the tracked pose T_ref_tool_i = [R_i t_i]
// (ref: the camera or the case frame) puts the tip, fixed in the tool frame at t_tip, at
// the one divot p:  R_i t_tip + t_i = p,  i.e.  [R_i | −I] [t_tip; p] = −t_i.  Stacked over
// the frames this is a linear least-squares problem in the six unknowns, solved here with
// a rank-revealing decomposition. Conventions: see transform.hpp (millimetres).
//
// The problem is well posed only when the orientations differ about two axes at least:
// turned about one axis alone, the tip is unknown along it (any point of that axis stays
// still). So the spread of the orientations is measured (their rotation vectors about
// their mean, along the principal axes of that cloud) and a swing too narrow about the
// second axis is refused, as is a fit whose residual says the tip moved in the divot or
// the poses are poor.
#include <span>
#include <string>

#include <Eigen/Core>

namespace ostd::model {

struct PivotOptions {
  double max_rms_mm = 1.0;         // refuse a fit whose RMS residual is larger
  double min_rotation_deg = 15.0;  // refuse when the second-widest swing is narrower
  int min_frames = 20;             // refuse fewer frames than this
};

struct PivotResult {
  // Empty when the calibration is accepted; otherwise why it is refused, in words for
  // the person holding the handpiece. The figures below are filled in either way when
  // the frames allowed a solution at all.
  std::string problem;
  bool ok() const { return problem.empty(); }
  Eigen::Vector3d tip_tool = Eigen::Vector3d::Zero();   // t_tip, tool frame
  Eigen::Vector3d pivot_ref = Eigen::Vector3d::Zero();  // p, the poses' reference frame
  // sqrt(mean_i |R_i t_tip + t_i − p|²): how far the frames' tips lie from the divot.
  double rms_mm = 0;
  double max_residual_mm = 0;
  // The widest span of the orientations (max − min of their rotation vectors along the
  // cloud's principal axes), the second widest, and the third: degrees. rotation_span_deg
  // is the second, the one the refusal looks at.
  double widest_span_deg = 0;
  double rotation_span_deg = 0;
  double third_span_deg = 0;
  int frames = 0;
};

PivotResult solve_pivot(std::span<const Eigen::Matrix4d> T_ref_tool, const PivotOptions& options);

}  // namespace ostd::model
