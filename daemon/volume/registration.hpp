#pragma once
// Places a scan in the case frame (the frame the case's meshes and markers are placed in)
// from paired fiducials: points picked in the scan and the same points measured on the
// model (e.g. with a tracked pointer). The rigid transform that fits them best in the
// least-squares sense (Umeyama's method, no scaling), its fiducial registration error, and
// the target registration error it predicts at a point of interest (Fitzpatrick, West and
// Maurer 1998), since a small FRE alone does not say the implant site is well placed.
#include <vector>

#include <Eigen/Core>

namespace ostd::volume {

struct FiducialFit {
  Eigen::Matrix4d T_case_patient = Eigen::Matrix4d::Identity();
  double fre_mm = 0;                 // RMS of the residuals
  std::vector<double> residuals_mm;  // per fiducial, in the order given
  // The expected TRE at `target` (case frame, mm) for a fiducial localisation error
  // estimated from this fit's FRE.
  double predicted_tre_mm(const Eigen::Vector3d& target) const;

  std::vector<Eigen::Vector3d> case_points;  // the fiducials as measured
};

// Throws ostd::Error when there are fewer than 3 pairs, the lists differ in length, the
// points are (nearly) collinear, or the FRE is above `max_fre_mm`; the message gives the
// FRE and the worst fiducial (1-based, as in the case file).
FiducialFit fit_fiducials(const std::vector<Eigen::Vector3d>& in_patient,
                          const std::vector<Eigen::Vector3d>& in_case, double max_fre_mm);

}  // namespace ostd::volume
