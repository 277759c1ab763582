#pragma once
/// @file
/// One frame of satloc's localization, ROS-free: the particle filter's predict / weigh /
/// resample cycle, then the online estimate (mode tracking) and, on demand, the smoothed
/// one (ancestry backtrack). The pf_localizer node wraps this class.

#include <Eigen/Core>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "satloc/pf/estimate.h"
#include "satloc/pf/fit_check.h"
#include "satloc/pf/integrity.h"
#include "satloc/pf/particle_filter.h"

namespace satloc::pf {

struct LocalizerParams {
  PfParams pf;
  ModeParams modes;
  IntegrityParams integrity;
  /// Whether the observations contradict the estimate (fit_check.h), outside the global phase.
  /// The radii reach out to the better offset as its evidence grows (FitCheck::doubtRadius);
  /// contradicted, the frame is lost in integrity.csv and its radii are at least fit.radius_m.
  FitCheckParams fit;
  /// Recovery from a contradicted estimate: this share of the particles moves, half around the
  /// better offset (N with fit_recover_sigma_m, fit_recover_sigma_rad), half evenly over the
  /// probes' disc (ParticleFilter::inject), and the sums start over. 0: no recovery (the
  /// estimate is only flagged).
  double fit_recover_share = 0.0;
  /// ... only when the better offset is unambiguous: its sum beats every place more than
  /// fit.min_offset_m from it by this (FitCheck::margin, nats).
  double fit_recover_margin_nats = 30.0;
  double fit_recover_sigma_m = 1.0;
  double fit_recover_sigma_rad = 0.03;
  /// Global localization starts with a softer satellite factor, wider noise, VO as the speed
  /// control (vo_gain_v 1) and no VO factor:
  /// among 50k particles, lucky wrong ones would otherwise outweigh the right hypothesis
  /// before the road's shape has told them apart (ci_small, 3 seeds: s_I 0.1 locked onto the
  /// opposite direction every time, 0.3 converged within 7 s every time). The tracking values
  /// of `pf` take over once the whole cloud's position std dev is below global_until_sigma_m.
  /// These defaults equal the core's own (WeightParams, MotionParams), tuned on the synthetic
  /// worlds of the tests; config/pf_localizer.yaml holds the values tuned on simulated drives.
  double global_s_I = 0.05;
  /// WeightParams::chamfer_background during the global phase (tracking keeps pf's): among 50k
  /// particles spread over the whole road, views that land on crosswalks and stop lines
  /// otherwise outweigh the truth (urban drive, first 5 s: 20 % of random road poses beat it,
  /// 6 % with 1.0).
  double global_chamfer_background = 0.0;
  double global_sigma_theta_rad = 0.03;
  double global_sigma_v_mps = 2.5;
  double global_until_sigma_m = 2.0;
  /// ... for this many frames in a row: one sharp observation (a GPS fix over a cloud spread
  /// by a gap) can collapse the cloud onto a few particles whose headings are still random.
  int global_until_frames = 10;
  /// Once the global phase is over, KLD-sampling is on for the rest of the run, so the 50k
  /// particles shrink to what the converged cloud needs.
  bool global_kld = true;
  /// The global phase's resampling keeps each hypothesis alive (see hypotheses.h) when
  /// global_hypotheses.enabled; tracking then resamples as `pf` says.
  HypothesisParams global_hypotheses;
  /// When the VO scale model starts (MotionParams::sigma_vo_scale, sigma_vo_scale_init). 0: at
  /// initialization. > 0: each particle's s stays 1 (no spread, no walk) until the whole cloud's
  /// position std dev has been under this (m) for vo_scale_start_frames frames in a row after the
  /// global phase; then s is drawn from N(1, sigma_vo_scale_init), clipped, and the walk begins.
  /// A wide spread at the start, while the position is still unknown, lets the map pair a wrong
  /// position with a wrong s (pf_localizer.test: 8.7 and 13.8 m off, seeds 2 and 3).
  double vo_scale_start_sigma_m = 0.0;
  int vo_scale_start_frames = 10;
  /// A faster walk of s while the scale is new: k tracking frames after the scale model has
  /// started, the walk's std dev per nominal frame is sigma_vo_scale + (sigma_vo_scale_early -
  /// sigma_vo_scale) exp(-k / vo_scale_early_frames). s is a constant of the VO, so the walk
  /// that lets the map find it (a 3 % error within 20 s) need not last: later, where the map
  /// cannot tell positions along the road apart, a fast walk lets s follow the wrong one.
  /// 0: the walk is sigma_vo_scale throughout.
  double sigma_vo_scale_early = 0.0;
  double vo_scale_early_frames = 100.0;
  /// After a known start and after a step that VO did not see (a blackout, a VO restart),
  /// tracking takes this MotionParams::vo_gain_v (and the VO scale model waits), until the whole cloud's position std dev has been under
  /// reacquire_until_sigma_m for reacquire_frames frames in a row. With vo_gain_v 1 the
  /// particles' speeds all follow VO again at once, so the cloud that the gap spread along the
  /// road hardly diffuses, and it stays on the first place the map favours (demo, 4.6 s
  /// without vision: 12-25 m off for tens of seconds); a speed memory (0) lets it drift to the
  /// truth. < 0: off (vo_gain_v throughout).
  double reacquire_vo_gain_v = -1.0;
  double reacquire_until_sigma_m = 1.0;
  int reacquire_frames = 30;
};

/// The observations of one frame.
struct FrameInput {
  double stamp = 0.0;
  OdometryStep step;
  std::vector<Eigen::Vector2f> top_view;  ///< feature cells in base_link (m); may be empty
  std::optional<Eigen::Vector3d> gps;     ///< map x, y and std dev (m), when a fix came
};

using StampedPath = std::vector<std::pair<double, Pose2>>;

class Localizer {
 public:
  explicit Localizer(const LocalizerParams& params);

  void setMap(std::shared_ptr<const PfMap> map) { filter_.setMap(std::move(map)); }
  /// Replaces the filter's parameters at run time (the state stays; during the global phase
  /// its overrides stay on top). @throws as pf::validate.
  void setPfParams(const PfParams& params);
  /// True from initGlobal until the cloud has converged (see LocalizerParams).
  bool globalPhase() const { return global_phase_; }
  /// The largest position standard deviation of the whole weighted particle cloud (m).
  double cloudSigma() const;
  /// Known and global initialization (see ParticleFilter). A negative speed `v` means
  /// unknown: the particles take the speed of the first regular VO step (dt at most three
  /// nominal frames).
  void initKnown(double stamp, const Pose2& mean, const Eigen::Matrix3d& cov, double v, std::size_t count);
  void initGlobal(double stamp, double v, std::size_t count);
  bool initialized() const { return filter_.initialized(); }
  /// False while the VO scale model waits for a converged cloud (vo_scale_start_sigma_m).
  bool voScaleStarted() const { return scale_started_; }
  /// True from a known start or a step VO did not see until the cloud has converged
  /// (reacquire_vo_gain_v).
  bool reacquiring() const { return reacquire_; }
  /// The walk of s per nominal frame in force now (sigma_vo_scale_early; 0 in the global phase
  /// and before the scale model starts).
  double voScaleWalk() const { return filter_.params().motion.sigma_vo_scale; }
  /// Global localization in the middle of a drive (a kidnapped filter): as initGlobal, but
  /// the online and smoothed paths so far are kept, and the later ones follow them.
  /// @throws as initGlobal.
  void relocalizeGlobal(double stamp, std::size_t count);

  /// One frame. @throws as ParticleFilter::predict.
  void update(const FrameInput& input);

  /// The online estimate (valid once initialized) and its covariance (x, y, theta).
  Pose2 online() const { return tracker_.pose(); }
  Eigen::Matrix3d onlineCovariance() const { return tracker_.covariance(); }
  /// The online estimates so far, one per frame.
  const StampedPath& onlinePath() const { return online_path_; }
  /// The integrity of each online estimate (the same stamps as onlinePath). A frame's row
  /// comes from the cloud and the covariance alone (lost during the global phase) until setFit
  /// gives the frame's fit.
  const std::vector<Integrity>& integrityPath() const { return integrity_path_; }
  /// The last frame's fit to its observations (LostMonitor: lost, likelihood drop in nats):
  /// recomputes its integrity row with them.
  void setFit(bool lost, double drop);
  /// The smoothed path: the lineage of the heaviest particle of the last frame.
  StampedPath smoothedPath() const;
  /// Writes both TUM files atomically, and the integrity rows (writeIntegrityCsv) unless
  /// `integrity_csv` is empty. @throws std::runtime_error naming the file.
  void writeTrajectories(const std::string& online_tum, const std::string& smoothed_tum,
                         const std::string& integrity_csv = "") const;

  const ParticleFilter& filter() const { return filter_; }
  const FitCheck& fitCheck() const { return fit_; }
  /// True when the last frame's estimate was contradicted (before any recovery of that frame).
  bool fitContradicted() const { return fit_contradicted_; }
  /// The contradicting offset of the last contradicted frame (east, north; m).
  const Eigen::Vector2d& fitOffset() const { return fit_offset_; }
  /// Recoveries from a contradicted estimate so far.
  int fitRecoveries() const { return fit_recoveries_; }
  const ModeTracker& tracker() const { return tracker_; }

 private:
  void estimate(OdometryStep step);
  /// Starts the VO scale model once the cloud has converged (vo_scale_start_sigma_m), then
  /// sets the walk of its age (sigma_vo_scale_early).
  void updateVoScale();
  /// At an initialization: the VO scale model waits again, and no reacquisition is on.
  void resetTrackingModels();
  /// Starts (unobserved step) or ends (converged cloud) the reacquisition after a gap.
  void updateReacquire(const OdometryStep& step);
  /// The fit check of the frame's estimate, and the recovery from a contradicted one.
  void checkFit(const FrameInput& in);
  /// Moves fit_recover_share of the particles towards the contradicting offset; the sums start over.
  void recoverFromFit();
  /// The filter's parameters for the current phase.
  PfParams phaseParams() const;

  LocalizerParams params_;
  ParticleFilter filter_;
  ModeTracker tracker_;
  StampedPath online_path_;
  std::vector<Integrity> integrity_path_;  ///< one row per online_path_ row
  SpreadRadii spread_;                     ///< of the last estimate (setFit widens it)
  StampedPath smoothed_prefix_;  ///< the smoothed path up to the last relocalizeGlobal
  bool speed_from_vo_ = false;  ///< the next update sets the particles' speed from its VO step
  bool global_phase_ = false;
  bool global_init_ = false;  ///< the last initialization was global
  int converged_frames_ = 0;  ///< consecutive frames of the global phase with a converged cloud
  bool scale_started_ = true;  ///< the VO scale model's spread and walk are on (vo_scale_start_sigma_m)
  int scale_frames_ = 0;       ///< consecutive tracking frames with a cloud under vo_scale_start_sigma_m
  int scale_age_ = 0;          ///< tracking frames since the scale model started (sigma_vo_scale_early)
  bool reacquire_ = false;     ///< after an unobserved step, until the cloud converges (reacquire_vo_gain_v)
  int reacquire_count_ = 0;    ///< consecutive frames of the reacquisition with a converged cloud
  FitCheck fit_;
  bool fit_contradicted_ = false;
  Eigen::Vector2d fit_offset_ = Eigen::Vector2d::Zero();
  int fit_recoveries_ = 0;
};

}  // namespace satloc::pf
