/**
 * @file car_check.h
 * @brief Whether a VO step is one a car can make (issue 13): the sideways slip of base_link,
 *        the yaw rate that its speed allows through the turning radius, and the forward
 *        acceleration, each judged beyond the step's own measurement noise.
 */
#pragma once

#include <string>

#include <Eigen/Geometry>

#include "satloc/odometry/motion.h"

namespace satloc {
namespace odometry {

/**
 * A car's limits; a step beyond any of them (by more than its noise) is rejected. Off by
 * default until the worlds sweep has judged it (config/visual_odometry.yaml: car_check).
 */
struct CarLimits {
  bool enabled = false;
  /** Sideways speed of base_link (m/s): a car does not slide; base_link moves along its heading. */
  double max_slip_mps = 0.5;
  /** |yaw rate| <= |forward speed| / min_turn_radius_m + yaw_rate_slack_rad_s. */
  double min_turn_radius_m = 5.0;
  /** What a car at rest may seem to turn by (rad/s), before the step's noise. */
  double yaw_rate_slack_rad_s = 0.05;
  /** Above any speed (rad/s): 60 deg/s, beyond the 45 deg/s that drives reach. */
  double max_yaw_rate_rad_s = 1.047;
  double min_accel_mps2 = -8.0;  ///< braking limit (m/s^2)
  double max_accel_mps2 = 5.0;   ///< acceleration limit (m/s^2)
  /** A limit counts as broken only beyond this many standard deviations of the step. */
  double noise_sigmas = 3.0;
  /**
   * The step's position std dev is taken as at least this (m): the fit's covariance claims a
   * few cm, but a frame placed 0.16 m off (ci_small, 10 Hz) gives a pair of steps, -0.16 and
   * +0.11 m, whose second, the correction, looked like 20 m/s^2 beside the first; rejected,
   * it left the error in. Gross false steps (metres) stay far beyond.
   */
  double step_noise_floor_m = 0.1;
  double yaw_noise_floor_rad = 0.005;  ///< the same for its yaw (rad)
};

/** @throws std::invalid_argument naming the first limit out of its range. */
void validate(const CarLimits& limits);

/** What check_car_step found. */
struct CarCheck {
  bool ok = true;
  std::string reason;          ///< the broken limit, with the figures (empty when ok)
  double speed_mps = 0.0;      ///< forward speed of base_link over the step
  double slip_mps = 0.0;       ///< its sideways speed
  double yaw_rate_rad_s = 0.0;
  double accel_mps2 = 0.0;     ///< (speed - previous speed) / dt; 0 without a previous speed
};

/**
 * @brief Checks one step of base_link (x forward, y left, z up).
 * @param step        pose of base_link at t in base_link at t - dt.
 * @param covariance  of the step (x, y, z, roll, pitch, yaw; m, rad).
 * @param dt          duration of the step (s, > 0).
 * @param previous_speed_mps  forward speed before the step; NaN when unknown (no acceleration check).
 */
CarCheck check_car_step(const Eigen::Isometry3d& step, const Matrix6d& covariance, double dt,
                        double previous_speed_mps, const CarLimits& limits);

}  // namespace odometry
}  // namespace satloc
