#include "satloc/odometry/car_check.h"

#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace satloc {
namespace odometry {

void validate(const CarLimits& l) {
  if (!(l.max_slip_mps > 0.0)) throw std::invalid_argument("car_max_slip must be > 0 (m/s)");
  if (!(l.min_turn_radius_m > 0.0)) throw std::invalid_argument("car_min_turn_radius must be > 0 (m)");
  if (!(l.yaw_rate_slack_rad_s >= 0.0) || !(l.max_yaw_rate_rad_s > 0.0)) {
    throw std::invalid_argument("car_yaw_rate_slack must be >= 0 and car_max_yaw_rate > 0 (rad/s)");
  }
  if (!(l.min_accel_mps2 < 0.0) || !(l.max_accel_mps2 > 0.0)) {
    throw std::invalid_argument("car_min_accel must be < 0 and car_max_accel > 0 (m/s^2)");
  }
  if (!(l.noise_sigmas >= 0.0)) throw std::invalid_argument("car_noise_sigmas must be >= 0");
  if (!(l.step_noise_floor_m >= 0.0) || !(l.yaw_noise_floor_rad >= 0.0)) {
    throw std::invalid_argument("car_step_noise_floor and car_yaw_noise_floor must be >= 0");
  }
}

namespace {

std::string describe(const char* what, double value, double limit, double sigma) {
  char text[160];
  std::snprintf(text, sizeof text, "%s %.2f beyond its limit %.2f (the step's sigma %.2f)", what, value, limit, sigma);
  return text;
}

}  // namespace

CarCheck check_car_step(const Eigen::Isometry3d& step, const Matrix6d& covariance, double dt,
                        double previous_speed_mps, const CarLimits& limits) {
  CarCheck c;
  if (!(dt > 0.0)) throw std::invalid_argument("check_car_step: dt must be > 0");
  const Eigen::Matrix3d& R = step.linear();
  c.speed_mps = step.translation().x() / dt;
  c.slip_mps = step.translation().y() / dt;
  c.yaw_rate_rad_s = std::atan2(R(1, 0), R(0, 0)) / dt;
  const auto sigma = [&](int i, double floor) { return std::max(std::sqrt(std::max(0.0, covariance(i, i))), floor) / dt; };
  const double k = limits.noise_sigmas;
  const double s_v = sigma(0, limits.step_noise_floor_m), s_slip = sigma(1, limits.step_noise_floor_m);
  const double s_yaw = sigma(5, limits.yaw_noise_floor_rad);
  if (!limits.enabled) return c;
  if (std::abs(c.slip_mps) - k * s_slip > limits.max_slip_mps) {
    c.ok = false;
    c.reason = describe("sideways slip (m/s)", c.slip_mps, limits.max_slip_mps, s_slip);
    return c;
  }
  const double allowed_yaw = std::min(limits.max_yaw_rate_rad_s, (std::abs(c.speed_mps) + k * s_v) /
                                      limits.min_turn_radius_m + limits.yaw_rate_slack_rad_s);
  if (std::abs(c.yaw_rate_rad_s) - k * s_yaw > allowed_yaw) {
    c.ok = false;
    c.reason = describe("yaw rate (rad/s) at its speed", c.yaw_rate_rad_s, allowed_yaw, s_yaw);
    return c;
  }
  if (std::isfinite(previous_speed_mps)) {
    c.accel_mps2 = (c.speed_mps - previous_speed_mps) / dt;
    const double s_a = s_v / dt;
    if (c.accel_mps2 - k * s_a > limits.max_accel_mps2 || c.accel_mps2 + k * s_a < limits.min_accel_mps2) {
      c.ok = false;
      c.reason = describe("acceleration (m/s^2)", c.accel_mps2,
                          c.accel_mps2 > 0.0 ? limits.max_accel_mps2 : limits.min_accel_mps2, s_a);
    }
  }
  return c;
}

}  // namespace odometry
}  // namespace satloc
