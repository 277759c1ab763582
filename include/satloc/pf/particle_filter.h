#pragma once
/// @file
/// The particle filter of Senlet & Elgammal (2011), DESIGN §6: VO-driven prediction, weights
/// from VO agreement, the road likelihood and the satellite chamfer cost (each switchable),
/// optional GPS, ESS-triggered low-variance resampling, KLD-sampling, augmented-MCL recovery
/// particles on the road, and the ancestry for the smoothed estimate.

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <random>
#include <vector>

#include "satloc/pf/ancestry.h"
#include "satloc/pf/hypotheses.h"
#include "satloc/pf/motion.h"
#include "satloc/pf/pf_map.h"

namespace satloc::pf {

/// The weight of DESIGN §6. A factor weight of 0 switches the factor off; other values
/// multiply its log (a tempering exponent).
struct WeightParams {
  /// Exponent of the VO agreement factors. Off by default: with MotionParams::vo_gain = 1
  /// the proposal already follows the VO step, and the factor would only undo the
  /// proposal's exploring noise. Turn it on with vo_gain = 0 (the paper's random walk).
  double vo_weight = 0.0;
  double s_theta = 2.0e-4;      ///< exp(-dtheta^2 / s_theta), rad^2
  double s_d = 0.02;            ///< exp(-dd^2 / s_d), m^2
  double road_weight = 1.0;     ///< exponent of I_RD(x, y)
  double chamfer_weight = 1.0;  ///< exponent of exp(-C / (s_I C_max))
  double s_I = 0.05;            ///< chamfer scale (unitless, C/C_max in [0, 1])
  int max_chamfer_points = 400; ///< top-view feature points used per particle (evenly subsampled)
  /// beta: the chamfer factor weighs C - beta C_bg, where C_bg is the mean I_MDT (/ C_max) at a
  /// fixed lattice over the top view's footprint (the bounding box of its points) at the same
  /// pose: how much better the view fits there than the same area's features fit random points.
  /// The one-sided chamfer alone favours feature-dense places (crosswalks, stop lines) for any
  /// view, noise included (urban drive: in the first 5 s, 20 % of random road poses beat the
  /// truth, 6 % with beta 1). 0: the paper's plain C.
  double chamfer_background = 0.0;
  double gps_weight = 1.0;      ///< exponent of the GPS factor
  double outside_likelihood = 1.0e-4;  ///< I_RD used off the map (particles that leave the map)
};

struct ResampleParams {
  double ess_fraction = 0.5;    ///< resample when ESS < ess_fraction * count
  /// Adapt the count by KLD-sampling: amcl's loop of draws until the bound is met gives the
  /// count, then low-variance resampling draws that many children.
  bool kld = false;
  double kld_epsilon = 0.02;    ///< KLD error bound
  double kld_z = 2.33;          ///< upper standard normal quantile (2.33: 99 %)
  double kld_cell_m = 1.0;      ///< histogram bin size in x and y (m)
  double kld_cell_rad = 0.1745; ///< histogram bin size in heading (rad)
  int min_particles = 300;
  int max_particles = 50000;
  double alpha_slow = 0.0;      ///< augmented MCL: slow average rate (0 = no recovery particles)
  double alpha_fast = 0.0;      ///< augmented MCL: fast average rate
  /// Recovery particles are injected (and resampling forced) only when their share
  /// 1 - w_fast / w_slow exceeds this, so tiny dips of the likelihood do not resample.
  double recovery_min_share = 0.01;
  /// Resampling that keeps each hypothesis' weight and a floor of particles (global
  /// localization); used instead of KLD and recovery particles while enabled.
  HypothesisParams hypotheses;
};

struct PfParams {
  MotionParams motion;
  WeightParams weight;
  ResampleParams resample;
  /// Poses drawn on the road (global initialization, recovery particles): this share takes the
  /// road's direction (either way, plus N(0, road_heading_sigma_rad)) where the map has one
  /// (PfMap::road_direction); the rest, and every pose at an intersection, a uniform heading.
  double road_heading_share = 0.0;
  double road_heading_sigma_rad = 0.1;
  uint64_t seed = 1;
  int threads_chunks = 16;       ///< parallel chunks (fixed, so results do not depend on the core count)
  bool keep_ancestry = true;
  int prune_every = 50;          ///< prune the ancestry every this many frames (0 = never)
};

/// @throws std::invalid_argument naming the first parameter out of its range.
void validate(const PfParams& params);

/// Statistics of the last finished frame.
struct FrameStats {
  double ess = 0.0;
  std::size_t count = 0;
  bool resampled = false;
  int recovery_particles = 0;
  std::size_t off_map = 0;           ///< particles outside the map's grid
  double log_mean_likelihood = 0.0;  ///< log of the weighted mean likelihood of this frame
  double w_slow = 0.0, w_fast = 0.0;
  int hypotheses = 0;                ///< hypotheses kept by the last hypothesis resampling (0: not used)
};

class ParticleFilter {
 public:
  explicit ParticleFilter(const PfParams& params);

  /// The map (shared, read-only); may be replaced at any time.
  /// @throws std::invalid_argument as PfMap::validate.
  void setMap(std::shared_ptr<const PfMap> map);
  const std::shared_ptr<const PfMap>& map() const { return map_; }
  const PfParams& params() const { return params_; }
  /// Replaces the parameters (the seed and the state stay). @throws as validate().
  void setParams(const PfParams& params);

  /// Initialization from given particles (equal weights; the log weights are ignored).
  /// @throws std::invalid_argument for an empty set or arrays of unequal length.
  void initParticles(double stamp, const Particles& particles);
  /// Known initialization: `count` particles ~ N(mean, cov) in (x, y, theta), speed v.
  void initKnown(double stamp, const Pose2& mean, const Eigen::Matrix3d& cov, double v, std::size_t count);
  /// Global initialization: uniform over the road mask, uniform heading, speed v.
  /// @throws std::runtime_error without a map with a road.
  void initGlobal(double stamp, double v, std::size_t count);
  bool initialized() const { return particles_.size() > 0; }
  /// Sets every particle's speed (m/s), e.g. from the first VO step when the start speed is
  /// unknown.
  void setSpeed(double v);
  /// Adds N(0, sigma) to each particle's VO scale factor s, clipped to [vo_scale_min,
  /// vo_scale_max] (the RNG of the filter: deterministic). @throws std::invalid_argument for
  /// sigma < 0.
  void spreadVoScales(double sigma);
  /// The stamp of the current frame (s).
  double stamp() const { return stamp_; }

  /// Starts frame `stamp`: prediction by the motion model, then the VO agreement factor and
  /// the road likelihood factor (if on). Off-map particles take `outside_likelihood`.
  /// @throws std::logic_error before initialization, std::invalid_argument for a step with
  /// dt <= 0 or a value that is not finite.
  void predict(double stamp, const OdometryStep& step);
  /// Multiplies in the chamfer factor; `points` are the top view's feature cells in base_link
  /// (x forward, y left, metres). No-op if the factor is off, there is no I_MDT, or no point.
  void weightChamfer(const std::vector<Eigen::Vector2f>& points);
  /// Multiplies in a GPS fix (map x, y) with isotropic std dev sigma (m).
  void weightGps(const Eigen::Vector2d& xy, double sigma_m);
  /// Ends the frame: records the ancestry, updates the augmented-MCL averages, resamples if
  /// the ESS is low (with KLD and recovery particles if enabled).
  void finishFrame();

  /// The chamfer cost C/C_max in [0, 1] of `points` (base_link) at `pose` on I_MDT, minus
  /// chamfer_background times that of the footprint's lattice (chamferLattice).
  double chamferCost(const Pose2& pose, const std::vector<Eigen::Vector2f>& points) const;
  /// The top view's points weightChamfer uses: an even subsample of at most max_chamfer_points.
  std::vector<Eigen::Vector2f> chamferPoints(const std::vector<Eigen::Vector2f>& points) const;
  /// At most n of `points`, evenly spread over their order (all of them when n >= their count).
  static std::vector<Eigen::Vector2f> evenSubsample(const std::vector<Eigen::Vector2f>& points, std::size_t n);
  /// The frame's observation log likelihood of `pose` as the filter weighs a particle there:
  /// the road factor and the chamfer factor of `points` (chamferPoints of the top view) with
  /// the current weights; not the VO factor, which compares a particle with its parent.
  double observationLogLikelihood(const Pose2& pose, const std::vector<Eigen::Vector2f>& points) const;
  /// Moves each particle with probability `share` to a pose drawn by `draw` (from the filter's
  /// RNG: deterministic), keeping its speed and VO scale, with no ancestor (as augmented MCL's
  /// recovery particles); then all weights are equal. Returns how many moved. Between frames
  /// (after finishFrame). @throws std::invalid_argument for a share outside [0, 1].
  std::size_t inject(double share, const std::function<Pose2(std::mt19937_64&)>& draw);
  /// The background lattice of chamfer_background: kChamferLattice points evenly over the
  /// bounding box of `points` (base_link, metres); empty for no points.
  static std::vector<Eigen::Vector2f> chamferLattice(const std::vector<Eigen::Vector2f>& points);
  static constexpr int kChamferLatticeX = 10, kChamferLatticeY = 6;

  const Particles& particles() const { return particles_; }
  std::vector<double> weights() const;
  const FrameStats& stats() const { return stats_; }
  const Ancestry& ancestry() const { return ancestry_; }
  /// Index of the heaviest particle.
  std::size_t heaviest() const;
  /// The smoothed path: the lineage of the heaviest particle of the last frame (weighed
  /// before that frame's resampling).
  std::vector<std::pair<double, Pose2>> smoothedPath() const { return ancestry_.backtrack(last_heaviest_); }

 private:
  void resample(double recovery_share);
  void resampleKeepingHypotheses(const std::vector<double>& w);
  std::vector<int32_t> kldChildren(const std::vector<double>& w);
  void startFrom(double stamp);
  /// Each particle's VO scale factor at initialization: N(1, sigma_vo_scale_init), clipped.
  void drawVoScales();
  Pose2 randomRoadPose(std::mt19937_64& rng) const;

  PfParams params_;
  std::shared_ptr<const PfMap> map_;
  Particles particles_;
  std::vector<int32_t> parents_;  ///< of the current particles in the previous recorded frame
  Ancestry ancestry_;
  FrameStats stats_;
  std::vector<double> log_weight_start_;  ///< normalized log weights at the frame's start
  double stamp_ = 0.0;
  std::size_t last_heaviest_ = 0;  ///< in the last recorded ancestry frame
  uint64_t frame_ = 0;
  std::mt19937_64 rng_;
  double w_slow_ = 0.0, w_fast_ = 0.0;
};

}  // namespace satloc::pf
