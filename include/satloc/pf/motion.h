#pragma once
/// @file
/// Particle state (x, y, theta, v) as structure-of-arrays, and the motion model of DESIGN §6,
/// with an optional per-particle VO scale factor (MotionParams::sigma_vo_scale).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace satloc::pf {

/// A planar pose in `map`: metres, yaw in radians from east, counter-clockwise.
struct Pose2 {
  double x = 0.0;
  double y = 0.0;
  double theta = 0.0;
};

/// The particles, one array per state component (cache-friendly, vectorizable loops).
struct Particles {
  std::vector<double> x, y, theta, v;
  /// Each particle's VO scale factor s (unitless): its speed follows s times the VO speed
  /// (MotionParams::sigma_vo_scale). A parameter of the particle, not part of the state (x, y,
  /// theta, v) of DESIGN §6; 1 unless the scale model is on.
  std::vector<double> vo_scale;
  std::vector<double> log_weight;  ///< natural log of the (normalized after each frame) weight

  std::size_t size() const { return x.size(); }
  void resize(std::size_t n);
  Pose2 pose(std::size_t i) const { return {x[i], y[i], theta[i]}; }
};

/// One visual odometry step between two frames.
struct OdometryStep {
  double dt = 0.1;           ///< seconds
  double dd_obs = 0.0;       ///< observed distance travelled (m, signed: forward > 0)
  double dtheta_obs = 0.0;   ///< observed yaw change (rad, CCW)
  /// false: VO did not see this step (it restarted across a gap, or jumped): the particles
  /// move by their own speeds and the motion noise alone, and the VO factor is left out.
  bool observed = true;
};

/// Noise of the prediction (DESIGN §6: theta' = theta + e_theta, v' = v + e_v).
struct MotionParams {
  /// Std dev of e_theta per nominal frame (rad). Wider than VO's own error: the noise is
  /// what lets the particles explore, above all during global localization, and the
  /// chamfer factor pins them down again (8 global runs on synthetic worlds, 50k
  /// particles: 0.03 rad with 1 m/s converged in 6, with 2.5 m/s in 7).
  double sigma_theta_rad = 0.03;
  double sigma_v_mps = 2.5;        ///< std dev of e_v per nominal frame (m/s): 0.25 m at 10 Hz
  /// The frame interval the sigmas are given for (s). Other intervals scale the noise by
  /// sqrt(dt / nominal_dt_s), as a random walk grows, so a gap in VO widens the cloud.
  double nominal_dt_s = 0.1;
  /// How much of the VO yaw change the proposal follows: theta' = theta + gain*dtheta_obs +
  /// e_theta. 0 is the paper's random walk (VO enters only through the weight); 1 (default)
  /// uses VO as the control input, which needs far fewer particles on bends.
  double vo_gain = 1.0;
  /// The same for the speed: v' = (1-gain_v) v + gain_v dd_obs/dt + e_v. Below 1 each
  /// particle's speed keeps a memory, so the filter can carry a VO scale error (VO that reads
  /// 2 % short) once the satellite factor has found it, instead of re-learning it every frame.
  double vo_gain_v = 1.0;
  /// The speed model's VO scale factor: v' = (1-gain_v) v + gain_v s' dd_obs/dt + e_v, where
  /// each particle's s' = s + e_s random-walks with this std dev per nominal frame (unitless),
  /// clipped to [vo_scale_min, vo_scale_max]. With vo_gain_v 1 the speed follows VO's
  /// accelerations at once, while the road and chamfer factors select the particles whose s
  /// undoes VO's scale error. 0: s stays as it is (1), the plain VO speed.
  double sigma_vo_scale = 0.0;
  /// Std dev of s about 1 at initialization (known and global), clipped to the bounds. With a
  /// wide start and a slow walk the map picks the scale early and the choice then holds
  /// through stretches where the map cannot tell positions along the road apart.
  double sigma_vo_scale_init = 0.0;
  double vo_scale_min = 0.8;   ///< lower bound of s
  double vo_scale_max = 1.25;  ///< upper bound of s
  /// Across a step that VO did not see (OdometryStep::observed false), the particles dead-
  /// reckon with physical noise instead of the exploration noise above: the speed changes by
  /// N(0, (sigma_accel_unobserved dt)^2) and the heading by N(0, (sigma_yaw_rate_unobserved
  /// dt)^2). sigma_v_mps's random walk would have spread a 5 s gap at 15 m/s over 90 m, where
  /// the chamfer factor then settled on a place 10 m off for a minute (demo, the nodelet
  /// manager killed).
  double sigma_accel_unobserved = 1.0;     ///< m/s^2
  double sigma_yaw_rate_unobserved = 0.1;  ///< rad/s
};

/// Samples the child of `state` (in place) for one step, with the given normal draws
/// n_theta, n_v, n_s ~ N(0, 1); `vo_scale` is the particle's s (see sigma_vo_scale).
inline void predictOne(double* x, double* y, double* theta, double* v, double* vo_scale, const OdometryStep& step,
                       const MotionParams& p, double n_theta, double n_v, double n_s) {
  const double scale = step.dt > 0.0 ? std::sqrt(step.dt / p.nominal_dt_s) : 0.0;
  if (!step.observed) {
    const double v0 = *v, dtheta = p.sigma_yaw_rate_unobserved * step.dt * n_theta;
    *v += p.sigma_accel_unobserved * step.dt * n_v;
    *x += step.dt * 0.5 * (v0 + *v) * std::cos(*theta + 0.5 * dtheta);
    *y += step.dt * 0.5 * (v0 + *v) * std::sin(*theta + 0.5 * dtheta);
    *theta += dtheta;
    return;
  }
  *theta += p.vo_gain * step.dtheta_obs + scale * p.sigma_theta_rad * n_theta;
  if (p.sigma_vo_scale > 0.0) {
    *vo_scale = std::min(p.vo_scale_max, std::max(p.vo_scale_min, *vo_scale + scale * p.sigma_vo_scale * n_s));
  }
  const double v_obs = step.dt > 0.0 ? *vo_scale * step.dd_obs / step.dt : 0.0;
  *v = (1.0 - p.vo_gain_v) * *v + p.vo_gain_v * v_obs + scale * p.sigma_v_mps * n_v;
  *x += step.dt * *v * std::cos(*theta);
  *y += step.dt * *v * std::sin(*theta);
}

/// When a VO step is not to be trusted (the node's ~max_vo_step, ~max_vo_speed, ~max_vo_yaw_rate).
struct StepLimits {
  double max_step_s = 1.0;        ///< a step over a longer gap: VO restarted across it
  double max_speed_mps = 70.0;    ///< a faster step is a jump
  double max_yaw_rate = 3.0;      ///< rad/s; a step turning faster is a jump too
};

/// Why the filter should take `step` as unobserved (OdometryStep::observed false), or "" when
/// VO saw it: VO restarted (`vo_restarted`, its twist covariance -1), a step that is not finite,
/// a gap over the limit, or a jump in distance or yaw. One rule for pf_localizer and the replay
/// bench (which reads recorded odometry as it is).
std::string untrustedStep(const OdometryStep& step, bool vo_restarted, const StepLimits& limits);

/// A seed for the RNG of one parallel chunk: a pure function of (seed, frame, chunk), so
/// results do not depend on the number of threads.
uint64_t chunkSeed(uint64_t seed, uint64_t frame, uint64_t chunk);

}  // namespace satloc::pf
