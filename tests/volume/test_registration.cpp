// The fiducial registration of a scan to the case frame.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "daemon/common/error.hpp"
#include "daemon/volume/registration.hpp"

namespace ostd::volume {
namespace {

Eigen::Matrix4d known_transform() {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
  T.topRightCorner<3, 1>() << 40, -12, 95;
  return T;
}

// Six fiducials around a jaw model, in the scan (patient mm).
std::vector<Eigen::Vector3d> fiducials_in_scan() {
  return {{-30, 10, 0}, {30, 10, 0}, {0, 40, 5}, {-25, -20, 15}, {25, -20, 15}, {0, 5, 30}};
}

std::vector<Eigen::Vector3d> measured(const std::vector<Eigen::Vector3d>& in_scan,
                                      const Eigen::Matrix4d& T, double sigma, std::mt19937& rng) {
  std::normal_distribution<double> noise(0.0, sigma);
  std::vector<Eigen::Vector3d> out;
  for (const Eigen::Vector3d& p : in_scan) {
    out.push_back(T.topLeftCorner<3, 3>() * p + T.topRightCorner<3, 1>() +
                  Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  }
  return out;
}

TEST(FiducialRegistration, ExactPairsGiveTheTransform) {
  std::mt19937 rng(1);
  const Eigen::Matrix4d T = known_transform();
  const FiducialFit fit =
      fit_fiducials(fiducials_in_scan(), measured(fiducials_in_scan(), T, 0, rng), 1.0);
  EXPECT_LT((fit.T_case_patient - T).norm(), 1e-9);
  EXPECT_LT(fit.fre_mm, 1e-9);
}

// With a localisation error of 0.3 mm per axis, the predicted TRE at the implant site
// matches the TRE of many such fits within 15 %.
TEST(FiducialRegistration, ThePredictedTargetErrorMatchesTheActualOne) {
  std::mt19937 rng(2);
  const Eigen::Matrix4d T = known_transform();
  const Eigen::Vector3d target_scan(10, -35, 20);  // outside the fiducials' middle
  const Eigen::Vector3d target_case =
      T.topLeftCorner<3, 3>() * target_scan + T.topRightCorner<3, 1>();
  double actual_sq = 0, predicted_sq = 0;
  const int runs = 2000;
  for (int r = 0; r < runs; ++r) {
    const FiducialFit fit =
        fit_fiducials(fiducials_in_scan(), measured(fiducials_in_scan(), T, 0.3, rng), 5.0);
    const Eigen::Vector3d moved = fit.T_case_patient.topLeftCorner<3, 3>() * target_scan +
                                  fit.T_case_patient.topRightCorner<3, 1>();
    actual_sq += (moved - target_case).squaredNorm();
    const double p = fit.predicted_tre_mm(target_case);
    predicted_sq += p * p;
  }
  const double actual = std::sqrt(actual_sq / runs), predicted = std::sqrt(predicted_sq / runs);
  std::printf("TRE at the target: %.3f mm over %d fits, predicted %.3f mm\n", actual, runs,
              predicted);
  EXPECT_NEAR(predicted, actual, 0.15 * actual);
}

std::string message_of(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b,
                       double max_fre = 1.0) {
  try {
    fit_fiducials(a, b, max_fre);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(FiducialRegistration, TooFewMismatchedOrCollinearPairsAreRefused) {
  const std::vector<Eigen::Vector3d> two = {{0, 0, 0}, {1, 0, 0}};
  EXPECT_NE(message_of(two, two).find("at least 3"), std::string::npos);
  const std::vector<Eigen::Vector3d> three = {{0, 0, 0}, {10, 0, 0}, {0, 10, 0}};
  EXPECT_NE(message_of(three, two).find("they are pairs"), std::string::npos);
  const std::vector<Eigen::Vector3d> line = {{0, 0, 0}, {10, 0, 0}, {20, 0, 0}, {30, 0, 0}};
  EXPECT_NE(message_of(line, line).find("one line"), std::string::npos);
}

// Two fiducials swapped on the model: the fit is poor and the message names one of them.
TEST(FiducialRegistration, APoorFitIsRefusedNamingTheWorstFiducial) {
  std::mt19937 rng(3);
  std::vector<Eigen::Vector3d> model = measured(fiducials_in_scan(), known_transform(), 0, rng);
  std::swap(model[1], model[4]);
  const std::string m = message_of(fiducials_in_scan(), model, 1.0);
  EXPECT_NE(m.find("is above the 1.00 mm allowed"), std::string::npos) << m;
  EXPECT_TRUE(m.find("fiducial 2 ") != std::string::npos ||
              m.find("fiducial 5 ") != std::string::npos)
      << m;
}

}  // namespace
}  // namespace ostd::volume
