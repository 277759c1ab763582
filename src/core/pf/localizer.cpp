#include "satloc/pf/localizer.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "satloc/pf/trajectory_io.h"

namespace satloc::pf {

Localizer::Localizer(const LocalizerParams& params)
    : params_(params), filter_(params.pf), tracker_(params.modes), fit_(params.fit) {
  validate(params.integrity);
  if (!(params.fit_recover_share >= 0.0 && params.fit_recover_share <= 1.0) || !(params.fit_recover_sigma_m >= 0.0) ||
      !(params.fit_recover_sigma_rad >= 0.0)) {
    throw std::invalid_argument("localizer parameter fit_recover_share must be in [0, 1] and fit_recover_sigma_m, "
                                "fit_recover_sigma_rad >= 0");
  }
}

void Localizer::initKnown(double stamp, const Pose2& mean, const Eigen::Matrix3d& cov, double v,
                          std::size_t count) {
  speed_from_vo_ = v < 0.0;
  global_phase_ = false;
  global_init_ = false;
  resetTrackingModels();
  // A known start is a cloud that must find the place, as after a gap (ci_small, a 5 m start:
  // the online error peaked at 3.6 m at 2-3 s with the VO speed at once, 1.5 m with a speed memory).
  reacquire_ = params_.reacquire_vo_gain_v >= 0.0;
  filter_.setParams(phaseParams());
  filter_.initKnown(stamp, mean, cov, speed_from_vo_ ? 0.0 : v, count);
  tracker_.reset();
  fit_.reset();
  fit_contradicted_ = false;
  online_path_.clear();
  integrity_path_.clear();
  smoothed_prefix_.clear();
  estimate(OdometryStep{});
}

void Localizer::initGlobal(double stamp, double v, std::size_t count) {
  speed_from_vo_ = v < 0.0;
  global_phase_ = true;
  global_init_ = true;
  converged_frames_ = 0;
  resetTrackingModels();
  filter_.setParams(phaseParams());
  filter_.initGlobal(stamp, speed_from_vo_ ? 0.0 : v, count);
  tracker_.reset();
  fit_.reset();
  fit_contradicted_ = false;
  online_path_.clear();
  integrity_path_.clear();
  smoothed_prefix_.clear();
  estimate(OdometryStep{});
}

void Localizer::relocalizeGlobal(double stamp, std::size_t count) {
  StampedPath online = std::move(online_path_);
  std::vector<Integrity> integrity = std::move(integrity_path_);
  StampedPath smoothed = smoothedPath();
  initGlobal(stamp, -1.0, count);
  // initGlobal's own first estimate (the start of the global phase, anywhere on the road)
  // is not kept: the previous estimate stands for this frame.
  online_path_ = std::move(online);
  integrity_path_ = std::move(integrity);
  smoothed_prefix_ = std::move(smoothed);
  while (!smoothed_prefix_.empty() && smoothed_prefix_.back().first >= stamp) smoothed_prefix_.pop_back();
}

StampedPath Localizer::smoothedPath() const {
  StampedPath path = smoothed_prefix_;
  for (const auto& row : filter_.smoothedPath()) {
    if (path.empty() || row.first > path.back().first) path.push_back(row);
  }
  return path;
}

void Localizer::update(const FrameInput& in) {
  // The start speed comes from the first regular VO step: a step across a gap (a paused bag,
  // a re-initialization between two drives) averages over the gap and says little.
  if (speed_from_vo_ && in.step.observed && in.step.dt > 0.0 && in.step.dt <= 3.0 * params_.pf.motion.nominal_dt_s) {
    filter_.setSpeed(in.step.dd_obs / in.step.dt);
    speed_from_vo_ = false;
  }
  filter_.predict(in.stamp, in.step);
  filter_.weightChamfer(in.top_view);
  if (in.gps) filter_.weightGps(in.gps->head<2>(), in.gps->z());
  filter_.finishFrame();
  if (global_phase_) {
    converged_frames_ = cloudSigma() < params_.global_until_sigma_m ? converged_frames_ + 1 : 0;
    if (converged_frames_ >= params_.global_until_frames) {
      global_phase_ = false;
      filter_.setParams(phaseParams());
    }
  }
  updateVoScale();
  updateReacquire(in.step);
  estimate(in.step);
  checkFit(in);
}

void Localizer::checkFit(const FrameInput& in) {
  fit_contradicted_ = false;
  if (!params_.fit.enabled) return;
  if (global_phase_ || (!in.step.observed && in.step.dt > 0.0)) {
    fit_.reset();  // no estimate to check yet, or a step that moved it by a guess
    return;
  }
  if (in.top_view.empty()) return;
  std::vector<Eigen::Vector2f> points = filter_.chamferPoints(in.top_view);
  if (params_.fit.points > 0) points = ParticleFilter::evenSubsample(points, static_cast<std::size_t>(params_.fit.points));
  fit_.update(tracker_.pose(), [&](const Pose2& p) { return filter_.observationLogLikelihood(p, points); });
  fit_contradicted_ = fit_.contradicted();
  if (fit_contradicted_) fit_offset_ = fit_.bestOffset();
  // The radii reach out to the better offset as its evidence grows (a tight cloud in the wrong
  // place is not trusted for its tightness); a contradicted estimate is lost, and its radii
  // cover the probes' whole disc: the truth is somewhere the map explains better, perhaps
  // farther than the best probe.
  const double doubt = fit_contradicted_ ? std::max(fit_.doubtRadius(), params_.fit.radius_m) : fit_.doubtRadius();
  // chi2 with 2 degrees of freedom: 9.21 at 0.99 against 5.99 at 0.95.
  const double region = params_.fit.region_nats;
  spread_.r95_m = std::max({spread_.r95_m, doubt, region > 0.0 ? fit_.regionRadius(region) : 0.0});
  spread_.r99_m = std::max({spread_.r99_m, doubt, region > 0.0 ? fit_.regionRadius(region * 9.21 / 5.99) : 0.0});
  integrity_path_.back() = protection(integrity_path_.back().stamp, spread_, fit_contradicted_, 0.0, params_.integrity);
  if (fit_contradicted_ && params_.fit_recover_share > 0.0 && fit_.margin() >= params_.fit_recover_margin_nats) {
    recoverFromFit();
  }
}

void Localizer::recoverFromFit() {
  // Half of the moved particles go around the best offset, half evenly over the probes' disc:
  // the sums' best is where the evidence has gathered, which a drifting offset (a heading
  // error) may have left.
  const Pose2 estimate = tracker_.pose(), best = shifted(estimate, fit_.bestOffset());
  const double sxy = params_.fit_recover_sigma_m, sth = params_.fit_recover_sigma_rad, r = params_.fit.radius_m;
  filter_.inject(params_.fit_recover_share, [&](std::mt19937_64& rng) {
    std::normal_distribution<double> normal;
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    if (unit(rng) < 0.5) return Pose2{best.x + sxy * normal(rng), best.y + sxy * normal(rng), best.theta + sth * normal(rng)};
    const double rho = r * std::sqrt(unit(rng)), phi = 2.0 * M_PI * unit(rng);
    return Pose2{estimate.x + rho * std::cos(phi), estimate.y + rho * std::sin(phi), estimate.theta + sth * normal(rng)};
  });
  fit_.reset();
  ++fit_recoveries_;
}

void Localizer::updateReacquire(const OdometryStep& step) {
  if (params_.reacquire_vo_gain_v < 0.0) return;
  const bool was = reacquire_;
  if (!step.observed && step.dt > 0.0) {
    reacquire_ = true;
    reacquire_count_ = 0;
  } else if (reacquire_) {
    reacquire_count_ = cloudSigma() < params_.reacquire_until_sigma_m ? reacquire_count_ + 1 : 0;
    if (reacquire_count_ >= params_.reacquire_frames) reacquire_ = false;
  }
  if (reacquire_ != was) filter_.setParams(phaseParams());
}

void Localizer::resetTrackingModels() {
  reacquire_ = false;
  reacquire_count_ = 0;
  scale_started_ = params_.vo_scale_start_sigma_m <= 0.0;
  scale_frames_ = 0;
  scale_age_ = 0;
}

void Localizer::updateVoScale() {
  // s waits while the speed has a memory (a reacquisition): it neither starts nor ages then.
  if (global_phase_ || reacquire_) return;
  if (scale_started_) {
    ++scale_age_;
    if (params_.sigma_vo_scale_early > 0.0) filter_.setParams(phaseParams());
    return;
  }
  scale_frames_ = cloudSigma() < params_.vo_scale_start_sigma_m ? scale_frames_ + 1 : 0;
  if (scale_frames_ < params_.vo_scale_start_frames) return;
  scale_started_ = true;
  filter_.setParams(phaseParams());
  filter_.spreadVoScales(params_.pf.motion.sigma_vo_scale_init);
}

void Localizer::setPfParams(const PfParams& params) {
  const PfParams old = params_.pf;
  params_.pf = params;
  try {
    filter_.setParams(phaseParams());
  } catch (...) {
    params_.pf = old;
    throw;
  }
}

PfParams Localizer::phaseParams() const {
  PfParams p = params_.pf;
  if (global_init_ && !global_phase_ && params_.global_kld) p.resample.kld = true;
  if (global_phase_) {
    p.weight.s_I = params_.global_s_I;
    p.weight.chamfer_background = params_.global_chamfer_background;
    p.motion.sigma_theta_rad = params_.global_sigma_theta_rad;
    p.motion.sigma_v_mps = params_.global_sigma_v_mps;
    // The VO is the speed control while the noise explores widely; a speed memory and the VO
    // factor belong to tracking (with them a GPS fix after a global start locked the cloud
    // onto a wrong heading in pf_localizer.test).
    p.motion.vo_gain_v = 1.0;
    p.motion.sigma_vo_scale = 0.0;  // each particle's VO scale factor stays as it is (1)
    p.weight.vo_weight = 0.0;
    p.resample.hypotheses = params_.global_hypotheses;
  }
  if (!scale_started_) {  // s stays 1 until the cloud has converged
    p.motion.sigma_vo_scale = 0.0;
    p.motion.sigma_vo_scale_init = 0.0;
  } else if (params_.sigma_vo_scale_early > 0.0 && !global_phase_) {
    const double late = p.motion.sigma_vo_scale, fade = std::exp(-scale_age_ / params_.vo_scale_early_frames);
    p.motion.sigma_vo_scale = late + (params_.sigma_vo_scale_early - late) * fade;
  }
  if (reacquire_ && !global_phase_) {  // a speed memory while the cloud finds the place again
    p.motion.vo_gain_v = params_.reacquire_vo_gain_v;
    p.motion.sigma_vo_scale = 0.0;  // s waits: its walk would take up the gap's error
  }
  return p;
}

double Localizer::cloudSigma() const {
  const Particles& P = filter_.particles();
  const std::vector<double> w = filter_.weights();
  double mx = 0.0, my = 0.0;
  for (std::size_t i = 0; i < P.size(); ++i) mx += w[i] * P.x[i], my += w[i] * P.y[i];
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (std::size_t i = 0; i < P.size(); ++i) {
    const Eigen::Vector2d d(P.x[i] - mx, P.y[i] - my);
    cov += w[i] * d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eigen(cov);
  return std::sqrt(std::max(0.0, eigen.eigenvalues().maxCoeff()));
}

void Localizer::estimate(OdometryStep step) {
  // The tracker's prediction moves a track by the particles' weighted mean speed, so that
  // with a speed memory (vo_gain_v < 1) it follows the speed the filter has learnt rather
  // than the raw VO step (on ci_small the two gave the same errors to 0.1 m: the mode
  // updates dominate).
  const std::vector<double> w = filter_.weights();
  const Particles& P = filter_.particles();
  if (!step.observed && step.dt > 0.0) {
    // The tracks' prediction across a step VO did not see is a guess (a 5 s blackout: 6-12 m
    // off), and the switching rule would hold it for frames: the estimate starts over from
    // this frame's modes, as the particles do.
    tracker_.reset();
  }
  if (step.dt > 0.0 && !w.empty()) {
    double v = 0.0;
    for (std::size_t i = 0; i < P.size(); ++i) v += w[i] * P.v[i];
    step.dd_obs = step.dt * v;
  }
  tracker_.update(step, extractModes(P, w, params_.modes));
  online_path_.emplace_back(filter_.stamp(), tracker_.pose());
  spread_ = spreadRadii(P, w, tracker_.pose(), tracker_.covariance(), params_.integrity);
  // Still localizing globally: not to be trusted (lost), whatever the LostMonitor says later.
  integrity_path_.push_back(protection(filter_.stamp(), spread_, global_phase_, 0.0, params_.integrity));
}

void Localizer::setFit(bool lost, double drop) {
  if (integrity_path_.empty()) return;
  integrity_path_.back() =
      protection(integrity_path_.back().stamp, spread_, lost || fit_contradicted_, drop, params_.integrity);
}

void Localizer::writeTrajectories(const std::string& online_tum, const std::string& smoothed_tum,
                                  const std::string& integrity_csv) const {
  writeTumAtomic(online_tum, online_path_);
  writeTumAtomic(smoothed_tum, smoothedPath());
  if (!integrity_csv.empty()) writeIntegrityCsv(integrity_csv, integrity_path_);
}

}  // namespace satloc::pf
