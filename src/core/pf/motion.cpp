#include "satloc/pf/motion.h"

#include <cstdio>

namespace satloc::pf {

void Particles::resize(std::size_t n) {
  x.resize(n);
  y.resize(n);
  theta.resize(n);
  v.resize(n);
  vo_scale.resize(n, 1.0);
  log_weight.resize(n);
}

std::string untrustedStep(const OdometryStep& step, bool vo_restarted, const StepLimits& limits) {
  char text[160];
  if (vo_restarted) return "visual_odometry restarted";
  if (!std::isfinite(step.dt) || !std::isfinite(step.dd_obs) || !std::isfinite(step.dtheta_obs)) {
    return "a step that is not finite (NaN or Inf in the odometry)";
  }
  if (step.dt > limits.max_step_s) {
    std::snprintf(text, sizeof text, "a gap of %.2f s, over ~max_vo_step %.1f s: visual_odometry restarted across it",
                  step.dt, limits.max_step_s);
    return text;
  }
  if (std::abs(step.dd_obs) > limits.max_speed_mps * step.dt) {
    std::snprintf(text, sizeof text, "a jump of %.1f m in %.2f s, over ~max_vo_speed %.0f m/s", std::abs(step.dd_obs),
                  step.dt, limits.max_speed_mps);
    return text;
  }
  if (std::abs(step.dtheta_obs) > limits.max_yaw_rate * step.dt) {
    std::snprintf(text, sizeof text, "a turn of %.2f rad in %.2f s, over ~max_vo_yaw_rate %.1f rad/s",
                  std::abs(step.dtheta_obs), step.dt, limits.max_yaw_rate);
    return text;
  }
  return "";
}

uint64_t chunkSeed(uint64_t seed, uint64_t frame, uint64_t chunk) {
  // SplitMix64 finalizer over a combination of the three: well-spread, cheap seeds.
  uint64_t z = seed * 0x9E3779B97F4A7C15ULL + frame * 0xBF58476D1CE4E5B9ULL + chunk * 0x94D049BB133111EBULL + 1;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

}  // namespace satloc::pf
