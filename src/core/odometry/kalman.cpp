#include "satloc/odometry/kalman.h"

#include <algorithm>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

namespace satloc {
namespace odometry {

ConstantAccelerationKF::ConstantAccelerationKF(const KalmanParams& params) : params_(params) { reset(); }

void ConstantAccelerationKF::reset() {
  x_.setZero();
  P_.setZero();
  const double sv = params_.initial_velocity_sigma;
  const double sa = params_.initial_acceleration_sigma;
  P_.topLeftCorner<6, 6>().diagonal().setConstant(sv * sv);
  P_.bottomRightCorner<6, 6>().diagonal().setConstant(sa * sa);
  initialized_ = false;
}

void ConstantAccelerationKF::predict(double dt) {
  if (!(dt > 0.0)) return;
  Matrix12d F = Matrix12d::Identity();
  F.topRightCorner<6, 6>().diagonal().setConstant(dt);
  // White jerk integrated over dt (the discrete Wiener acceleration model per axis).
  Matrix12d Q = Matrix12d::Zero();
  for (int k = 0; k < 6; ++k) {
    const double q = k < 3 ? params_.jerk_linear : params_.jerk_angular;
    Q(k, k) = q * dt * dt * dt / 3.0;
    Q(k, k + 6) = Q(k + 6, k) = q * dt * dt / 2.0;
    Q(k + 6, k + 6) = q * dt;
  }
  x_ = F * x_;
  P_ = F * P_ * F.transpose() + Q;
}

void ConstantAccelerationKF::update(const Vector6d& velocity, const Matrix6d& covariance) {
  Matrix6d R = 0.5 * (covariance + covariance.transpose());
  const double floor = params_.min_measurement_sigma * params_.min_measurement_sigma;
  for (int k = 0; k < 6; ++k) R(k, k) = std::max(R(k, k), floor);
  if (!initialized_) {
    // The first measurement sets the velocity; the acceleration keeps its prior.
    x_.head<6>() = velocity;
    P_.topLeftCorner<6, 6>() = R;
    P_.topRightCorner<6, 6>().setZero();
    P_.bottomLeftCorner<6, 6>().setZero();
    initialized_ = true;
    return;
  }
  // H = [I 0]: the innovation covariance is the velocity block plus R.
  const Matrix6d S = P_.topLeftCorner<6, 6>() + R;
  const Eigen::Matrix<double, 12, 6> PHt = P_.leftCols<6>();
  const Eigen::Matrix<double, 12, 6> K = Eigen::LDLT<Matrix6d>(S).solve(PHt.transpose()).transpose();
  x_ += K * (velocity - x_.head<6>());
  P_ -= K * PHt.transpose();
  P_ = 0.5 * (P_ + P_.transpose());
}

Vector6d increment_to_velocity(const Eigen::Isometry3d& increment, double dt) {
  const Eigen::AngleAxisd aa(increment.linear());
  Vector6d v;
  v.head<3>() = increment.translation() / dt;
  v.tail<3>() = aa.axis() * aa.angle() / dt;
  return v;
}

Eigen::Isometry3d velocity_to_increment(const Vector6d& velocity, double dt) {
  Eigen::Isometry3d inc = Eigen::Isometry3d::Identity();
  const Eigen::Vector3d w = velocity.tail<3>() * dt;
  const double angle = w.norm();
  if (angle > 0.0) inc.linear() = Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
  inc.translation() = velocity.head<3>() * dt;
  return inc;
}

}  // namespace odometry
}  // namespace satloc
