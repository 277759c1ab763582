// Known-answer tests of the protection radius (pf/integrity.h): the weighted radius of a cloud,
// the Gaussian radius, the widening by the likelihood's drop, the covariance that carries the
// radius, the Localizer's rows beside its online path, and integrity.csv.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "satloc/pf/integrity.h"
#include "satloc/pf/localizer.h"

using namespace satloc::pf;

namespace {

Particles ring(const std::vector<double>& radii) {
  Particles p;
  p.resize(radii.size());
  for (std::size_t i = 0; i < radii.size(); ++i) {
    p.x[i] = 10.0 + radii[i] * std::cos(0.7 * i);
    p.y[i] = -5.0 + radii[i] * std::sin(0.7 * i);
    p.theta[i] = 0.0;
  }
  return p;
}

}  // namespace

TEST(PfIntegrity, WeightedRadiusIsTheSmallestDiscHoldingTheShare) {
  // Four particles at 1, 2, 3 and 4 m from (10, -5) with weights 0.5, 0.3, 0.15, 0.05.
  const Particles p = ring({3.0, 1.0, 4.0, 2.0});
  const std::vector<double> w = {0.15, 0.5, 0.05, 0.3};
  const std::vector<double> r = weightedRadii(p, w, {10.0, -5.0}, {0.5, 0.8, 0.95, 0.96, 1.0, 0.3});
  EXPECT_NEAR(r[0], 1.0, 1e-9);  // 0.5 is held by the first alone
  EXPECT_NEAR(r[1], 2.0, 1e-9);  // 0.8 = 0.5 + 0.3
  EXPECT_NEAR(r[2], 3.0, 1e-9);  // 0.95
  EXPECT_NEAR(r[3], 4.0, 1e-9);  // just over 0.95 needs the last one
  EXPECT_NEAR(r[4], 4.0, 1e-9);
  EXPECT_NEAR(r[5], 1.0, 1e-9);
  // Unnormalized weights give the same radii; no weight gives 0.
  const std::vector<double> w10 = {1.5, 5.0, 0.5, 3.0};
  EXPECT_NEAR(weightedRadii(p, w10, {10.0, -5.0}, {0.8})[0], 2.0, 1e-9);
  EXPECT_EQ(weightedRadii(p, {0.0, 0.0, 0.0, 0.0}, {10.0, -5.0}, {0.95})[0], 0.0);
}

TEST(PfIntegrity, GaussianCloudsRadiusMatchesTheRayleighQuantile) {
  // An isotropic 2D Gaussian of sigma 2 m: the distance is Rayleigh, so its p-quantile is
  // sigma sqrt(-2 ln(1 - p)): 4.895 m at 95 %, 6.070 m at 99 %.
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n(0.0, 2.0);
  Particles p;
  p.resize(200000);
  for (std::size_t i = 0; i < p.size(); ++i) p.x[i] = n(rng), p.y[i] = n(rng), p.theta[i] = 0.0;
  const std::vector<double> w(p.size(), 1.0 / p.size());
  const std::vector<double> r = weightedRadii(p, w, {0.0, 0.0}, {0.95, 0.99});
  EXPECT_NEAR(r[0], 2.0 * std::sqrt(-2.0 * std::log(0.05)), 0.03);
  EXPECT_NEAR(r[1], 2.0 * std::sqrt(-2.0 * std::log(0.01)), 0.05);
  const Eigen::Matrix2d cov = Eigen::Vector2d(4.0, 1.0).asDiagonal();  // the largest sigma, 2 m, counts
  EXPECT_NEAR(gaussianRadius(cov, 0.95), 4.8955, 1e-3);
  EXPECT_NEAR(gaussianRadius(cov, 0.99), 6.0697, 1e-3);
}

TEST(PfIntegrity, ASecondModeWithWeightWidensTheRadiusToReachIt) {
  // 90 % of the weight within 0.5 m, 10 % in a mode 14 m along the road: the 95 % disc must
  // reach the second mode, though the active track alone is tight.
  Particles p;
  p.resize(20);
  std::vector<double> w(20);
  for (int i = 0; i < 20; ++i) {
    const bool far = i >= 18;
    p.x[i] = far ? 14.0 : 0.02 * i, p.y[i] = 0.0, p.theta[i] = 0.0;
    w[i] = 0.05;
  }
  const Eigen::Matrix3d tight = Eigen::Vector3d(0.09, 0.09, 1e-4).asDiagonal();
  const IntegrityParams params;
  const SpreadRadii s = spreadRadii(p, w, {0.0, 0.0, 0.0}, tight, params);
  EXPECT_NEAR(s.r95_m, 14.0, 1e-9);
  EXPECT_NEAR(s.r99_m, 14.0, 1e-9);
}

TEST(PfIntegrity, TheDropWidensTheRadiiAndTheFloorHolds) {
  IntegrityParams params;
  params.spread_gain = 1.5;
  params.floor_m = 0.5;
  params.drop_scale_nats = 5.0;
  const Particles p = ring({1.0, 1.0, 1.0, 1.0});
  const std::vector<double> w(4, 0.25);
  const Eigen::Matrix3d cov = Eigen::Vector3d(0.01, 0.01, 1e-4).asDiagonal();  // 0.1 m: the cloud's 1 m counts
  const SpreadRadii s = spreadRadii(p, w, {10.0, -5.0, 0.0}, cov, params);
  EXPECT_NEAR(s.r95_m, 1.5, 1e-9);
  const Integrity calm = protection(3.0, s, false, -2.0, params);  // a likelihood above average: no change
  EXPECT_NEAR(calm.radius95_m, 1.5, 1e-9);
  EXPECT_FALSE(calm.lost);
  const Integrity fallen = protection(3.0, s, true, 10.0, params);  // 10 nats below: times 3
  EXPECT_NEAR(fallen.radius95_m, 4.5, 1e-9);
  EXPECT_TRUE(fallen.lost);
  EXPECT_DOUBLE_EQ(fallen.stamp, 3.0);
  const Integrity tiny = protection(3.0, SpreadRadii{0.1, 0.2}, false, 0.0, params);
  EXPECT_DOUBLE_EQ(tiny.radius95_m, 0.5);
  EXPECT_DOUBLE_EQ(tiny.radius99_m, 0.5);
  params.spread_gain = 0.0;
  EXPECT_THROW(validate(params), std::invalid_argument);
}

TEST(PfIntegrity, ThePublishedCovarianceHasTheRadiusAsIts95PercentCircle) {
  const Eigen::Matrix3d cov = Eigen::Vector3d(0.25, 0.04, 0.01).asDiagonal();
  const Eigen::Matrix3d wide = protectedCovariance(cov, 4.8955);  // sigma 2 m
  EXPECT_NEAR(gaussianRadius(wide.topLeftCorner<2, 2>(), 0.95), 4.8955, 1e-3);
  EXPECT_DOUBLE_EQ(wide(2, 2), 0.01);  // the heading is left alone
  // A covariance already wider than the radius stays as it is.
  const Eigen::Matrix3d same = protectedCovariance(cov, 0.5);
  EXPECT_TRUE(same.isApprox(cov));
}

TEST(PfIntegrity, TheLocalizerKeepsARowPerOnlineEstimateAndWritesTheCsv) {
  LocalizerParams params;
  params.pf.motion.sigma_v_mps = 0.01;  // the cloud keeps its start: sigma 1 m
  params.pf.motion.sigma_theta_rad = 1e-4;
  Localizer loc(params);
  loc.initKnown(100.0, {0.0, 0.0, 0.0}, Eigen::Vector3d(1.0, 1.0, 0.01).asDiagonal(), 5.0, 500);
  for (int k = 1; k <= 5; ++k) {
    FrameInput in;
    in.stamp = 100.0 + 0.1 * k;
    in.step.dt = 0.1;
    in.step.dd_obs = 0.5;
    loc.update(in);
    loc.setFit(k == 5, k == 5 ? 5.0 : 0.0);
  }
  ASSERT_EQ(loc.integrityPath().size(), loc.onlinePath().size());
  for (std::size_t i = 0; i < loc.onlinePath().size(); ++i) {
    EXPECT_DOUBLE_EQ(loc.integrityPath()[i].stamp, loc.onlinePath()[i].first);
    EXPECT_GE(loc.integrityPath()[i].radius99_m, loc.integrityPath()[i].radius95_m);
  }
  // A cloud of sigma about 1 m: the 95 % radius is about 2.4 m before the last frame's drop of
  // 5 nats doubled it.
  EXPECT_NEAR(loc.integrityPath()[4].radius95_m, 2.45, 0.5);
  EXPECT_TRUE(loc.integrityPath()[5].lost);
  EXPECT_NEAR(loc.integrityPath()[5].radius95_m, 2.0 * loc.integrityPath()[4].radius95_m,
              0.3 * loc.integrityPath()[4].radius95_m);
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "satloc_test_integrity";
  std::filesystem::create_directories(dir);
  loc.writeTrajectories((dir / "on.tum").string(), (dir / "sm.tum").string(), (dir / "integrity.csv").string());
  std::ifstream csv(dir / "integrity.csv");
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "stamp,lost,radius95_m,radius99_m");
  int rows = 0;
  std::string last;
  while (std::getline(csv, line)) ++rows, last = line;
  EXPECT_EQ(rows, 6);
  EXPECT_EQ(last.substr(0, 13), "100.500000,1,");
  std::filesystem::remove_all(dir);
}
