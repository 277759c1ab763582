#include "satloc/pf/particle_filter.h"

#include <opencv2/core/utility.hpp>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>
#include <unordered_set>

#include "satloc/pf/resampling.h"

namespace satloc::pf {
namespace {

constexpr double kPi = 3.14159265358979323846;

double wrapAngle(double a) { return std::atan2(std::sin(a), std::cos(a)); }

// Runs body(begin, end, rng) over `n` items in a fixed number of chunks, each with its own
// RNG seeded from (seed, frame, chunk), so that the result does not depend on the threads.
// cv::parallel_for_ spreads the chunks over OpenCV's thread pool.
template <typename Body>
void forChunks(std::size_t n, int chunks, uint64_t seed, uint64_t frame, const Body& body) {
  chunks = std::max(1, std::min<int>(chunks, static_cast<int>(std::max<std::size_t>(n, 1))));
  cv::parallel_for_(cv::Range(0, chunks), [&](const cv::Range& range) {
    for (int c = range.start; c < range.end; ++c) {
      std::mt19937_64 rng(chunkSeed(seed, frame, static_cast<uint64_t>(c)));
      body(n * c / chunks, n * (c + 1) / chunks, rng);
    }
  });
}

void require(bool ok, const char* what) {
  if (!ok) throw std::invalid_argument(std::string("pf parameter ") + what);
}

// The top view's points in pixel units of the map (x forward, y left, divided by the resolution).
std::vector<Eigen::Vector2f> toPixelUnits(const std::vector<Eigen::Vector2f>& points, double resolution) {
  std::vector<Eigen::Vector2f> out(points.size());
  const float k = static_cast<float>(1.0 / resolution);
  for (std::size_t i = 0; i < points.size(); ++i) out[i] = points[i] * k;
  return out;
}

// Mean of I_MDT (metres) at the points (pixel units, base_link) placed at `pose`: the sparse chamfer
// sum. Image rows grow southwards, so a point's northing enters v with a minus sign.
double meanFeatureDistance(const PfMap& m, const Pose2& pose, const std::vector<Eigen::Vector2f>& pts) {
  const Eigen::Vector2d uv0 = m.grid.mapToPixel(Eigen::Vector2d(pose.x, pose.y));
  const float u0 = static_cast<float>(uv0.x()), v0 = static_cast<float>(uv0.y());
  const float c = static_cast<float>(std::cos(pose.theta)), s = static_cast<float>(std::sin(pose.theta));
  const float outside = 255.0f;  // off the map: the clip, C_max
  const ImageView<uint8_t> mdt(m.satellite_features_distance);
  float sum = 0.0f;
  for (const Eigen::Vector2f& p : pts) sum += mdt.sample(u0 + c * p.x() - s * p.y(), v0 - (s * p.x() + c * p.y()), outside);
  return static_cast<double>(sum) * m.featureDistanceStep() / static_cast<double>(pts.size());
}

}  // namespace

void validate(const PfParams& p) {
  require(p.motion.sigma_theta_rad >= 0.0, "motion.sigma_theta_rad must be >= 0");
  require(p.motion.sigma_v_mps >= 0.0, "motion.sigma_v_mps must be >= 0");
  require(p.motion.nominal_dt_s > 0.0, "motion.nominal_dt_s must be > 0");
  require(p.motion.sigma_accel_unobserved >= 0.0 && p.motion.sigma_yaw_rate_unobserved >= 0.0,
          "motion.sigma_accel_unobserved and motion.sigma_yaw_rate_unobserved must be >= 0");
  require(p.motion.vo_gain >= 0.0 && p.motion.vo_gain <= 1.0, "motion.vo_gain must be in [0, 1]");
  require(p.motion.vo_gain_v >= 0.0 && p.motion.vo_gain_v <= 1.0, "motion.vo_gain_v must be in [0, 1]");
  require(p.motion.sigma_vo_scale >= 0.0 && p.motion.sigma_vo_scale_init >= 0.0,
          "motion.sigma_vo_scale and sigma_vo_scale_init must be >= 0");
  require(p.motion.vo_scale_min > 0.0 && p.motion.vo_scale_min <= 1.0 && p.motion.vo_scale_max >= 1.0,
          "motion.vo_scale_min must be in (0, 1] and motion.vo_scale_max >= 1");
  const WeightParams& w = p.weight;
  require(w.vo_weight >= 0.0 && w.road_weight >= 0.0 && w.chamfer_weight >= 0.0 && w.gps_weight >= 0.0,
          "weights (vo_weight, road_weight, chamfer_weight, gps_weight) must be >= 0");
  require(w.s_theta > 0.0, "weight.s_theta must be > 0");
  require(w.s_d > 0.0, "weight.s_d must be > 0");
  require(w.s_I > 0.0, "weight.s_I must be > 0");
  require(w.max_chamfer_points >= 1, "weight.max_chamfer_points must be >= 1");
  require(w.chamfer_background >= 0.0 && w.chamfer_background <= 1.0, "weight.chamfer_background must be in [0, 1]");
  require(w.outside_likelihood > 0.0 && w.outside_likelihood <= 1.0, "weight.outside_likelihood must be in (0, 1]");
  const ResampleParams& r = p.resample;
  require(r.ess_fraction >= 0.0 && r.ess_fraction <= 1.0, "resample.ess_fraction must be in [0, 1]");
  require(r.kld_epsilon > 0.0 && r.kld_cell_m > 0.0 && r.kld_cell_rad > 0.0,
          "resample.kld_epsilon, kld_cell_m and kld_cell_rad must be > 0");
  require(r.min_particles >= 1 && r.max_particles >= r.min_particles,
          "resample.min_particles must be >= 1 and <= max_particles");
  require(r.alpha_slow >= 0.0 && r.alpha_fast >= 0.0 && r.alpha_slow <= 1.0 && r.alpha_fast <= 1.0,
          "resample.alpha_slow and alpha_fast must be in [0, 1]");
  validate(r.hypotheses);
  require(p.road_heading_share >= 0.0 && p.road_heading_share <= 1.0, "road_heading_share must be in [0, 1]");
  require(p.road_heading_sigma_rad >= 0.0, "road_heading_sigma_rad must be >= 0");
  require(p.threads_chunks >= 1, "threads_chunks must be >= 1");
  require(p.prune_every >= 0, "prune_every must be >= 0");
}

ParticleFilter::ParticleFilter(const PfParams& params) : params_(params), rng_(params.seed) { validate(params_); }

void ParticleFilter::setParams(const PfParams& params) {
  validate(params);
  params_ = params;
}

void ParticleFilter::setMap(std::shared_ptr<const PfMap> map) {
  if (map) map->validate();
  map_ = std::move(map);
}

void ParticleFilter::startFrom(double stamp) {
  const std::size_t n = particles_.size();
  std::fill(particles_.log_weight.begin(), particles_.log_weight.end(), -std::log(static_cast<double>(n)));
  parents_.assign(n, -1);
  ancestry_.clear();
  stamp_ = stamp;
  w_slow_ = w_fast_ = 0.0;
  log_weight_start_.clear();
  finishFrame();
}

void ParticleFilter::initParticles(double stamp, const Particles& particles) {
  const std::size_t n = particles.x.size();
  if (n == 0 || particles.y.size() != n || particles.theta.size() != n || particles.v.size() != n ||
      (!particles.vo_scale.empty() && particles.vo_scale.size() != n)) {
    throw std::invalid_argument("initParticles: an empty particle set or arrays of unequal length");
  }
  particles_ = particles;
  particles_.log_weight.resize(n);
  if (particles_.vo_scale.empty()) particles_.vo_scale.assign(n, 1.0);
  for (double& t : particles_.theta) t = wrapAngle(t);
  startFrom(stamp);
}

void ParticleFilter::initKnown(double stamp, const Pose2& mean, const Eigen::Matrix3d& cov, double v,
                               std::size_t count) {
  if (count == 0) throw std::invalid_argument("initKnown: the particle count must be > 0");
  const Eigen::LLT<Eigen::Matrix3d> llt(cov);
  if (llt.info() != Eigen::Success) throw std::invalid_argument("initKnown: the covariance is not positive definite");
  const Eigen::Matrix3d L = llt.matrixL();
  particles_.resize(count);
  std::normal_distribution<double> normal;
  for (std::size_t i = 0; i < count; ++i) {
    const Eigen::Vector3d d = L * Eigen::Vector3d(normal(rng_), normal(rng_), normal(rng_));
    particles_.x[i] = mean.x + d.x();
    particles_.y[i] = mean.y + d.y();
    particles_.theta[i] = wrapAngle(mean.theta + d.z());
    particles_.v[i] = v;
  }
  drawVoScales();
  startFrom(stamp);
}

void ParticleFilter::drawVoScales() {
  particles_.vo_scale.assign(particles_.size(), 1.0);
  spreadVoScales(params_.motion.sigma_vo_scale_init);
}

void ParticleFilter::spreadVoScales(double sigma) {
  if (!(sigma >= 0.0)) throw std::invalid_argument("spreadVoScales: sigma must be >= 0");
  if (sigma == 0.0) return;
  const MotionParams& m = params_.motion;
  std::normal_distribution<double> normal(0.0, sigma);
  for (double& s : particles_.vo_scale) s = std::min(m.vo_scale_max, std::max(m.vo_scale_min, s + normal(rng_)));
}

Pose2 ParticleFilter::randomRoadPose(std::mt19937_64& rng) const {
  const PfMap& m = *map_;
  const int32_t cell = m.road_cells[std::uniform_int_distribution<std::size_t>(0, m.road_cells.size() - 1)(rng)];
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const Eigen::Vector2d uv(cell % m.road.cols - 0.5 + unit(rng), cell / m.road.cols - 0.5 + unit(rng));
  const Eigen::Vector2d xy = m.grid.pixelToMap(uv);
  double theta = kPi * (2.0 * unit(rng) - 1.0);
  // Cars drive along the road: most poses take its direction (the uniform draw above picks
  // which way round), the others keep the uniform heading in case the map's direction is wrong.
  const float along = params_.road_heading_share > 0.0 ? m.roadDirection(uv.x(), uv.y()) : NAN;
  if (std::isfinite(along) && unit(rng) < params_.road_heading_share) {
    theta = along + (theta < 0.0 ? kPi : 0.0) + params_.road_heading_sigma_rad * std::normal_distribution<double>()(rng);
  }
  return {xy.x(), xy.y(), wrapAngle(theta)};
}

void ParticleFilter::initGlobal(double stamp, double v, std::size_t count) {
  if (!map_ || map_->road_cells.empty()) throw std::runtime_error("initGlobal: global initialization needs a road map");
  if (count == 0) throw std::invalid_argument("initGlobal: the particle count must be > 0");
  std::vector<Pose2> poses(count);
  for (Pose2& p : poses) p = randomRoadPose(rng_);
  // Tile order (32 m tiles): neighbours in memory are neighbours on the map, so the chamfer
  // loop reuses the cached map around them. Resampling keeps the order.
  const auto tile = [&](const Pose2& p) {
    const Eigen::Vector2d uv = map_->grid.mapToPixel(Eigen::Vector2d(p.x, p.y)) * (map_->grid.resolution / 32.0);
    return static_cast<int64_t>(std::floor(uv.y())) * 1000000 + static_cast<int64_t>(std::floor(uv.x()));
  };
  std::stable_sort(poses.begin(), poses.end(), [&](const Pose2& a, const Pose2& b) { return tile(a) < tile(b); });
  particles_.resize(count);
  for (std::size_t i = 0; i < count; ++i) {
    const Pose2& p = poses[i];
    particles_.x[i] = p.x;
    particles_.y[i] = p.y;
    particles_.theta[i] = p.theta;
    particles_.v[i] = v;
  }
  drawVoScales();
  startFrom(stamp);
}

void ParticleFilter::predict(double stamp, const OdometryStep& step) {
  if (!initialized()) throw std::logic_error("ParticleFilter::predict before initialization");
  if (!(step.dt > 0.0) || !std::isfinite(step.dt) || !std::isfinite(step.dd_obs) || !std::isfinite(step.dtheta_obs)) {
    throw std::invalid_argument("ParticleFilter::predict: odometry step needs dt > 0 and finite values");
  }
  stamp_ = stamp;
  ++frame_;
  log_weight_start_ = particles_.log_weight;
  const MotionParams& mp = params_.motion;
  const WeightParams& wp = params_.weight;
  const PfMap* map = map_.get();
  const bool road = wp.road_weight > 0.0 && map && !map->road_likelihood.empty();
  const float outside = static_cast<float>(wp.outside_likelihood);
  // s_theta and s_d are given for a nominal frame; the disagreement between a particle's
  // motion and VO grows with the step, so a step of k frames widens them by k^2. Unscaled, a
  // 30 s gap collapsed 50000 particles onto the one whose speed happened to fit the gap.
  const double steps = std::max(1.0, step.dt / mp.nominal_dt_s);
  const double s_theta = wp.s_theta * steps * steps, s_d = wp.s_d * steps * steps;
  Particles& P = particles_;
  forChunks(P.size(), params_.threads_chunks, params_.seed, frame_,
            [&](std::size_t begin, std::size_t end, std::mt19937_64& rng) {
    std::normal_distribution<double> normal;
    // Without the scale walk the draws (n_v first) stay those of the plain model.
    const bool scale_walk = mp.sigma_vo_scale > 0.0;
    for (std::size_t i = begin; i < end; ++i) {
      const double theta_parent = P.theta[i];
      const double n_v = normal(rng), n_theta = normal(rng), n_s = scale_walk ? normal(rng) : 0.0;
      predictOne(&P.x[i], &P.y[i], &P.theta[i], &P.v[i], &P.vo_scale[i], step, mp, n_theta, n_v, n_s);
      double lw = 0.0;
      if (wp.vo_weight > 0.0 && step.observed) {
        // DESIGN §6: dtheta_i = (theta_i - theta_j) - dtheta_obs, dd_i = dt v_i - dd_obs.
        const double dtheta = (P.theta[i] - theta_parent) - step.dtheta_obs;
        const double dd = step.dt * P.v[i] - step.dd_obs;
        lw -= wp.vo_weight * (dtheta * dtheta / s_theta + dd * dd / s_d);
      }
      if (road) {
        const float ird = sampleBilinear(map->road_likelihood, map->grid, P.x[i], P.y[i], outside);
        lw += wp.road_weight * std::log(std::max(ird, 1e-12f));
      }
      P.theta[i] = wrapAngle(P.theta[i]);
      P.log_weight[i] += lw;
    }
  });
}

void ParticleFilter::setSpeed(double v) {
  if (!std::isfinite(v)) throw std::invalid_argument("pf: setSpeed needs a finite speed");
  std::fill(particles_.v.begin(), particles_.v.end(), v);
}

std::vector<Eigen::Vector2f> ParticleFilter::chamferLattice(const std::vector<Eigen::Vector2f>& points) {
  if (points.empty()) return {};
  Eigen::Vector2f lo = points[0], hi = points[0];
  for (const Eigen::Vector2f& p : points) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  std::vector<Eigen::Vector2f> lattice;
  lattice.reserve(kChamferLatticeX * kChamferLatticeY);
  // Cell centres of an even split of the box.
  for (int i = 0; i < kChamferLatticeX; ++i) {
    for (int j = 0; j < kChamferLatticeY; ++j) {
      lattice.emplace_back(lo.x() + (hi.x() - lo.x()) * (i + 0.5f) / kChamferLatticeX,
                           lo.y() + (hi.y() - lo.y()) * (j + 0.5f) / kChamferLatticeY);
    }
  }
  return lattice;
}

double ParticleFilter::chamferCost(const Pose2& pose, const std::vector<Eigen::Vector2f>& points) const {
  if (!map_ || map_->satellite_features_distance.empty() || points.empty()) return 0.0;
  const double res = map_->grid.resolution, beta = params_.weight.chamfer_background;
  double c = meanFeatureDistance(*map_, pose, toPixelUnits(points, res));
  if (beta > 0.0) c -= beta * meanFeatureDistance(*map_, pose, toPixelUnits(chamferLattice(points), res));
  return c / map_->distance_max_m;
}

void ParticleFilter::weightChamfer(const std::vector<Eigen::Vector2f>& points) {
  const WeightParams& wp = params_.weight;
  if (wp.chamfer_weight <= 0.0 || !map_ || map_->satellite_features_distance.empty() || points.empty() ||
      !initialized()) {
    return;
  }
  std::vector<Eigen::Vector2f> used = chamferPoints(points);
  const std::vector<Eigen::Vector2f> lattice =
      wp.chamfer_background > 0.0 ? toPixelUnits(chamferLattice(points), map_->grid.resolution) : std::vector<Eigen::Vector2f>{};
  used = toPixelUnits(used, map_->grid.resolution);
  const PfMap& m = *map_;
  // DESIGN §6: exp(-C_i / (s_I C_max)), C_i the mean distance at the feature cells (less beta
  // times the footprint's, see chamfer_background).
  const double k = wp.chamfer_weight / (wp.s_I * m.distance_max_m), kb = k * wp.chamfer_background;
  Particles& P = particles_;
  forChunks(P.size(), params_.threads_chunks, params_.seed, frame_,
            [&](std::size_t begin, std::size_t end, std::mt19937_64&) {
    for (std::size_t i = begin; i < end; ++i) {
      const Pose2 pose = P.pose(i);
      P.log_weight[i] -= k * meanFeatureDistance(m, pose, used);
      if (kb > 0.0) P.log_weight[i] += kb * meanFeatureDistance(m, pose, lattice);
    }
  });
}

std::vector<Eigen::Vector2f> ParticleFilter::evenSubsample(const std::vector<Eigen::Vector2f>& points, std::size_t n) {
  n = std::min(n, points.size());
  std::vector<Eigen::Vector2f> used(n);
  for (std::size_t k = 0; k < n; ++k) used[k] = points[k * points.size() / n];
  return used;
}

std::vector<Eigen::Vector2f> ParticleFilter::chamferPoints(const std::vector<Eigen::Vector2f>& points) const {
  // An even subsample keeps the cost's spatial spread while bounding the work per particle.
  return evenSubsample(points, static_cast<std::size_t>(params_.weight.max_chamfer_points));
}

double ParticleFilter::observationLogLikelihood(const Pose2& pose, const std::vector<Eigen::Vector2f>& points) const {
  const WeightParams& wp = params_.weight;
  double ll = 0.0;
  if (wp.road_weight > 0.0 && map_ && !map_->road_likelihood.empty()) {
    const float ird = sampleBilinear(map_->road_likelihood, map_->grid, pose.x, pose.y,
                                     static_cast<float>(wp.outside_likelihood));
    ll += wp.road_weight * std::log(std::max(ird, 1e-12f));
  }
  if (wp.chamfer_weight > 0.0) ll -= wp.chamfer_weight * chamferCost(pose, points) / wp.s_I;
  return ll;
}

std::size_t ParticleFilter::inject(double share, const std::function<Pose2(std::mt19937_64&)>& draw) {
  if (!(share >= 0.0 && share <= 1.0)) throw std::invalid_argument("inject: the share must be in [0, 1]");
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Particles& P = particles_;
  std::size_t moved = 0;
  for (std::size_t i = 0; i < P.size(); ++i) {
    if (unit(rng_) >= share) continue;
    const Pose2 p = draw(rng_);
    P.x[i] = p.x;
    P.y[i] = p.y;
    P.theta[i] = wrapAngle(p.theta);
    if (i < parents_.size()) parents_[i] = -1;
    ++moved;
  }
  std::fill(P.log_weight.begin(), P.log_weight.end(), -std::log(static_cast<double>(std::max<std::size_t>(1, P.size()))));
  return moved;
}

void ParticleFilter::weightGps(const Eigen::Vector2d& xy, double sigma_m) {
  if (params_.weight.gps_weight <= 0.0 || !initialized()) return;
  if (!(sigma_m > 0.0) || !xy.allFinite()) throw std::invalid_argument("weightGps: a fix needs finite x, y and sigma > 0");
  const double k = params_.weight.gps_weight / (2.0 * sigma_m * sigma_m);
  for (std::size_t i = 0; i < particles_.size(); ++i) {
    const double dx = particles_.x[i] - xy.x(), dy = particles_.y[i] - xy.y();
    particles_.log_weight[i] -= k * (dx * dx + dy * dy);
  }
}

void ParticleFilter::finishFrame() {
  double log_sum = 0.0;
  const std::vector<double> w = normalizedWeights(particles_.log_weight, &log_sum);
  for (std::size_t i = 0; i < w.size(); ++i) particles_.log_weight[i] = std::log(std::max(w[i], 1e-300));
  stats_ = FrameStats{};
  stats_.count = particles_.size();
  // The weights were normalized at the frame's start, so log_sum is the log of the
  // weighted mean likelihood of this frame (amcl's w_avg), used by augmented MCL.
  const ResampleParams& rp = params_.resample;
  if (!log_weight_start_.empty()) {
    stats_.log_mean_likelihood = log_sum;
    const double w_avg = std::exp(log_sum);
    w_slow_ = w_slow_ == 0.0 ? w_avg : w_slow_ + rp.alpha_slow * (w_avg - w_slow_);
    w_fast_ = w_fast_ == 0.0 ? w_avg : w_fast_ + rp.alpha_fast * (w_avg - w_fast_);
  }
  stats_.w_slow = w_slow_;
  stats_.w_fast = w_fast_;
  double sq = 0.0;
  for (double wi : w) sq += wi * wi;
  stats_.ess = sq > 0.0 ? 1.0 / sq : 0.0;
  for (std::size_t i = 0; map_ && i < particles_.size(); ++i) {
    stats_.off_map += map_->contains(particles_.x[i], particles_.y[i]) ? 0 : 1;
  }
  if (params_.keep_ancestry) {
    ancestry_.addFrame(stamp_, particles_, parents_);
    if (params_.prune_every > 0 && ancestry_.frames() % params_.prune_every == 0) ancestry_.prune();
  }
  last_heaviest_ = heaviest();
  for (std::size_t i = 0; i < parents_.size(); ++i) parents_[i] = static_cast<int32_t>(i);
  log_weight_start_.clear();
  const bool recovery_on = rp.alpha_slow > 0.0 && rp.alpha_fast > 0.0 && w_slow_ > 0.0 && map_ &&
                           !map_->road_cells.empty();
  const double share = recovery_on ? std::max(0.0, 1.0 - w_fast_ / w_slow_) : 0.0;
  const bool recover = share > rp.recovery_min_share;
  if (stats_.ess < rp.ess_fraction * static_cast<double>(particles_.size()) || recover) {
    resample(recover ? share : 0.0);
  }
}

std::vector<int32_t> ParticleFilter::kldChildren(const std::vector<double>& w) {
  // amcl's adaptive count: draw until the KLD bound for the bins occupied so far is met.
  const ResampleParams& rp = params_.resample;
  std::vector<double> cdf(w.size());
  std::partial_sum(w.begin(), w.end(), cdf.begin());
  std::unordered_set<int64_t> bins;
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const std::size_t max_n = static_cast<std::size_t>(rp.max_particles);
  std::size_t count = 0;
  while (count < max_n) {
    const std::size_t i = std::min<std::size_t>(
        std::lower_bound(cdf.begin(), cdf.end(), unit(rng_) * cdf.back()) - cdf.begin(), w.size() - 1);
    ++count;
    const int64_t bx = static_cast<int64_t>(std::floor(particles_.x[i] / rp.kld_cell_m));
    const int64_t by = static_cast<int64_t>(std::floor(particles_.y[i] / rp.kld_cell_m));
    const int64_t bt = static_cast<int64_t>(std::floor((particles_.theta[i] + kPi) / rp.kld_cell_rad));
    bins.insert((bx & 0x1FFFFF) | ((by & 0x1FFFFF) << 21) | ((bt & 0xFFFF) << 42));
    if (count >= static_cast<std::size_t>(rp.min_particles) &&
        static_cast<double>(count) >= kldParticleCount(bins.size(), rp.kld_epsilon, rp.kld_z)) {
      break;
    }
  }
  // The count is what KLD-sampling is for; the children themselves come from low-variance
  // resampling, which has a lower variance than amcl's independent draws.
  return lowVarianceResample(w, count, rng_);
}

void ParticleFilter::resample(double recovery_share) {
  const std::vector<double> w = normalizedWeights(particles_.log_weight);
  if (params_.resample.hypotheses.enabled) {
    resampleKeepingHypotheses(w);
    return;
  }
  std::vector<int32_t> chosen = params_.resample.kld ? kldChildren(w) : lowVarianceResample(w, w.size(), rng_);
  const std::size_t count = chosen.size();
  Particles next;
  next.resize(count);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  stats_.recovery_particles = 0;
  for (std::size_t k = 0; k < count; ++k) {
    const int32_t j = chosen[k];
    if (recovery_share > 0.0 && unit(rng_) < recovery_share) {
      // Augmented MCL: a fresh pose on the road, with no ancestor.
      const Pose2 p = randomRoadPose(rng_);
      next.x[k] = p.x;
      next.y[k] = p.y;
      next.theta[k] = p.theta;
      chosen[k] = -1;
      ++stats_.recovery_particles;
    } else {
      next.x[k] = particles_.x[j];
      next.y[k] = particles_.y[j];
      next.theta[k] = particles_.theta[j];
    }
    next.v[k] = particles_.v[j];
    next.vo_scale[k] = particles_.vo_scale[j];
    next.log_weight[k] = -std::log(static_cast<double>(count));
  }
  // As amcl: after injecting, restart the averages so that recovery does not persist.
  if (stats_.recovery_particles > 0) w_slow_ = w_fast_ = 0.0;
  particles_ = std::move(next);
  parents_ = std::move(chosen);
  stats_.resampled = true;
  stats_.count = count;
}

void ParticleFilter::resampleKeepingHypotheses(const std::vector<double>& w) {
  HypothesisResample r = resampleHypotheses(particles_, w, w.size(), params_.resample.hypotheses, rng_);
  const std::size_t count = r.parents.size();
  Particles next;
  next.resize(count);
  for (std::size_t k = 0; k < count; ++k) {
    const int32_t j = r.parents[k];
    next.x[k] = particles_.x[j];
    next.y[k] = particles_.y[j];
    next.theta[k] = particles_.theta[j];
    next.v[k] = particles_.v[j];
    next.vo_scale[k] = particles_.vo_scale[j];
  }
  next.log_weight = std::move(r.log_weight);
  particles_ = std::move(next);
  parents_ = std::move(r.parents);
  stats_.resampled = true;
  stats_.count = count;
  stats_.hypotheses = r.hypotheses;
}

std::vector<double> ParticleFilter::weights() const { return normalizedWeights(particles_.log_weight); }

std::size_t ParticleFilter::heaviest() const {
  const auto& lw = particles_.log_weight;
  return lw.empty() ? 0 : static_cast<std::size_t>(std::max_element(lw.begin(), lw.end()) - lw.begin());
}

}  // namespace satloc::pf
