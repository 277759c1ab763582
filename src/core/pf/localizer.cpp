#include "satloc/pf/localizer.h"

#include "satloc/pf/trajectory_io.h"

namespace satloc::pf {

Localizer::Localizer(const LocalizerParams& params)
    : params_(params), filter_(params.pf), tracker_(params.modes) {}

void Localizer::initKnown(double stamp, const Pose2& mean, const Eigen::Matrix3d& cov, double v,
                          std::size_t count) {
  speed_from_vo_ = v < 0.0;
  filter_.initKnown(stamp, mean, cov, speed_from_vo_ ? 0.0 : v, count);
  tracker_.reset();
  online_path_.clear();
  estimate(OdometryStep{});
}

void Localizer::initGlobal(double stamp, double v, std::size_t count) {
  speed_from_vo_ = v < 0.0;
  filter_.initGlobal(stamp, speed_from_vo_ ? 0.0 : v, count);
  tracker_.reset();
  online_path_.clear();
  estimate(OdometryStep{});
}

void Localizer::update(const FrameInput& in) {
  if (speed_from_vo_ && in.step.dt > 0.0) {
    filter_.setSpeed(in.step.dd_obs / in.step.dt);
    speed_from_vo_ = false;
  }
  filter_.predict(in.stamp, in.step);
  filter_.weightChamfer(in.top_view);
  if (in.gps) filter_.weightGps(in.gps->head<2>(), in.gps->z());
  filter_.finishFrame();
  estimate(in.step);
}

void Localizer::estimate(OdometryStep step) {
  // The tracker's prediction moves a track by the particles' weighted mean speed: with a
  // speed memory (vo_gain_v < 1) it carries the VO scale error the filter has learnt, where
  // the raw VO step would make the online estimate lag behind the particles.
  const std::vector<double> w = filter_.weights();
  const Particles& P = filter_.particles();
  if (step.dt > 0.0 && !w.empty()) {
    double v = 0.0;
    for (std::size_t i = 0; i < P.size(); ++i) v += w[i] * P.v[i];
    step.dd_obs = step.dt * v;
  }
  tracker_.update(step, extractModes(P, w, params_.modes));
  online_path_.emplace_back(filter_.stamp(), tracker_.pose());
}

void Localizer::writeTrajectories(const std::string& online_tum, const std::string& smoothed_tum) const {
  writeTumAtomic(online_tum, online_path_);
  writeTumAtomic(smoothed_tum, smoothedPath());
}

}  // namespace satloc::pf
