/**
 * @file kalman.h
 * @brief Kalman filter with a constant-acceleration model over the 6-DOF velocity of the
 *        camera, as the paper applies to StereoScan's output.
 */
#pragma once

#include <Eigen/Core>

#include "satloc/odometry/motion.h"

namespace satloc {
namespace odometry {

/** Noise settings of the constant-acceleration Kalman filter. */
struct KalmanParams {
  double jerk_linear = 2.0;         ///< Spectral density of the linear jerk ((m/s^3)^2 s).
  double jerk_angular = 0.5;        ///< Spectral density of the angular jerk ((rad/s^3)^2 s).
  double initial_velocity_sigma = 10.0;      ///< Prior std of each velocity component (m/s, rad/s).
  double initial_acceleration_sigma = 5.0;   ///< Prior std of each acceleration component (m/s^2, rad/s^2).
  double min_measurement_sigma = 1e-3;       ///< Floor on a velocity measurement's std (m/s, rad/s).
};

/**
 * @brief State x = (v, a): the 6-DOF velocity (vx, vy, vz, wx, wy, wz) of the camera in its
 *        own frame and its time derivative. Prediction v <- v + a dt, a <- a, with white
 *        jerk noise; the measurement is the velocity of one VO increment.
 */
class ConstantAccelerationKF {
 public:
  using Vector12d = Eigen::Matrix<double, 12, 1>;
  using Matrix12d = Eigen::Matrix<double, 12, 12>;

  explicit ConstantAccelerationKF(const KalmanParams& params = KalmanParams());

  /** Forgets the state: the next update initializes the velocity. */
  void reset();
  /** True once at least one measurement has been fused. */
  bool initialized() const { return initialized_; }

  /** Propagates the state by dt seconds (dt > 0). */
  void predict(double dt);
  /** Fuses a measured velocity with its 6x6 covariance. */
  void update(const Vector6d& velocity, const Matrix6d& covariance);

  /** The velocity estimate (m/s, rad/s). */
  Vector6d velocity() const { return x_.head<6>(); }
  /** The acceleration estimate (m/s^2, rad/s^2). */
  Vector6d acceleration() const { return x_.tail<6>(); }
  /** The covariance of the velocity estimate. */
  Matrix6d velocity_covariance() const { return P_.topLeftCorner<6, 6>(); }

 private:
  KalmanParams params_;
  Vector12d x_;
  Matrix12d P_;
  bool initialized_ = false;
};

/** The velocity (x,y,z,roll,pitch,yaw order) of an increment that took dt seconds. */
Vector6d increment_to_velocity(const Eigen::Isometry3d& increment, double dt);
/** The increment a constant velocity makes in dt seconds (inverse of increment_to_velocity). */
Eigen::Isometry3d velocity_to_increment(const Vector6d& velocity, double dt);

}  // namespace odometry
}  // namespace satloc
