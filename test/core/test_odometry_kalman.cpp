// The constant-acceleration Kalman filter on a known constant-acceleration sequence.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "satloc/odometry/kalman.h"

using satloc::odometry::ConstantAccelerationKF;
using satloc::odometry::Matrix6d;
using satloc::odometry::Vector6d;

TEST(OdometryKalman, ConvergesToTrueVelocityAndAcceleration) {
  Vector6d v0, a;
  v0 << 0.1, 0.0, 5.0, 0.0, 0.1, 0.0;  // forward 5 m/s, turning 0.1 rad/s
  a << 0.0, 0.0, 1.0, 0.0, 0.02, 0.0;  // speeding up by 1 m/s^2
  const double dt = 0.1, sigma = 0.05;
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, sigma);
  // The sequence has no jerk: a small process noise is the matching model.
  satloc::odometry::KalmanParams params;
  params.jerk_linear = params.jerk_angular = 1e-3;
  ConstantAccelerationKF kf(params);
  double sq_err = 0.0, sq_meas = 0.0;
  int counted = 0;
  for (int k = 0; k <= 150; ++k) {
    if (k > 0) kf.predict(dt);
    const Vector6d truth = v0 + a * (k * dt);
    Vector6d z = truth;
    for (int i = 0; i < 6; ++i) z[i] += noise(rng);
    kf.update(z, Matrix6d::Identity() * sigma * sigma);
    if (k >= 100) {
      sq_err += (kf.velocity() - truth).squaredNorm();
      sq_meas += (z - truth).squaredNorm();
      ++counted;
    }
  }
  const Vector6d truth = v0 + a * (150 * dt);
  EXPECT_LT((kf.velocity() - truth).cwiseAbs().maxCoeff(), 0.04);
  EXPECT_LT((kf.acceleration() - a).cwiseAbs().maxCoeff(), 0.15);
  // Filtering: the estimate is closer to the truth than the raw measurements.
  EXPECT_LT(std::sqrt(sq_err / counted), 0.7 * std::sqrt(sq_meas / counted));
  EXPECT_TRUE(kf.initialized());
}

TEST(OdometryKalman, PredictionExtrapolatesAndGrowsUncertainty) {
  ConstantAccelerationKF kf;
  Vector6d v = Vector6d::Zero();
  for (int k = 0; k <= 60; ++k) {
    if (k > 0) kf.predict(0.1);
    v[2] = 2.0 + 0.5 * k * 0.1;  // exact measurements, 0.5 m/s^2
    kf.update(v, Matrix6d::Identity() * 1e-6);
  }
  const double var_before = kf.velocity_covariance()(2, 2);
  for (int k = 0; k < 10; ++k) kf.predict(0.1);  // one second without measurements
  EXPECT_NEAR(kf.velocity()[2], 2.0 + 0.5 * 7.0, 0.05);
  EXPECT_GT(kf.velocity_covariance()(2, 2), 10.0 * var_before);
  kf.reset();
  EXPECT_FALSE(kf.initialized());
  EXPECT_EQ(kf.velocity().norm(), 0.0);
}

TEST(OdometryKalman, IncrementVelocityRoundTrip) {
  Vector6d v;
  v << 0.2, -0.1, 12.0, 0.01, 0.3, -0.02;
  const Eigen::Isometry3d inc = satloc::odometry::velocity_to_increment(v, 0.1);
  EXPECT_NEAR(inc.translation().z(), 1.2, 1e-12);
  const Vector6d back = satloc::odometry::increment_to_velocity(inc, 0.1);
  EXPECT_LT((back - v).norm(), 1e-9);
}
