#pragma once
// The filter's likelihood factors at the ground truth against those of its particles, frame by
// frame (satloc_pf_replay's ~truth_tum): is the truth less likely than the mode the filter
// locks onto (the observation model fails), or more likely but without particles near it
// (the particle management fails)? Bench code, not part of the core.
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <optional>
#include <ostream>
#include <vector>

#include "satloc/mapping/trajectory.h"
#include "satloc/pf/localizer.h"

namespace satloc::bench {

// The planar pose of a trajectory at `stamp` (nullopt outside it).
inline std::optional<pf::Pose2> planarAt(const mapping::Trajectory& t, double stamp) {
  const auto pose = t.at(stamp, 0.06);
  if (!pose) return std::nullopt;
  const Eigen::Matrix3d r = pose->linear();
  return pf::Pose2{pose->translation().x(), pose->translation().y(), std::atan2(r(1, 0), r(0, 0))};
}

// The frame's observation log likelihood of one pose, as the filter weighs it (road and
// chamfer factors with the current phase's weights; the VO factor is left out: it compares a
// particle with its parent, not a pose with the map).
struct PoseFactors {
  double road = 0.0;     // I_RD
  double chamfer = 0.0;  // C / C_max
  double log_likelihood = 0.0;
};

inline PoseFactors poseFactors(const pf::ParticleFilter& f, const pf::Pose2& p, const std::vector<Eigen::Vector2f>& pts) {
  const pf::WeightParams& wp = f.params().weight;
  PoseFactors out;
  out.road = pf::sampleBilinear(f.map()->road_likelihood, f.map()->grid, p.x, p.y, static_cast<float>(wp.outside_likelihood));
  out.chamfer = pts.empty() ? 0.0 : f.chamferCost(p, pts);
  out.log_likelihood = wp.road_weight * std::log(std::max(out.road, 1e-12)) - wp.chamfer_weight * out.chamfer / wp.s_I;
  return out;
}

// The filter's even subsample of the top view's points.
inline std::vector<Eigen::Vector2f> chamferSubsample(const pf::ParticleFilter& f, const std::vector<Eigen::Vector2f>& pts) {
  const std::size_t n = std::min<std::size_t>(pts.size(), static_cast<std::size_t>(f.params().weight.max_chamfer_points));
  std::vector<Eigen::Vector2f> used(n);
  for (std::size_t k = 0; k < n; ++k) used[k] = pts[k * pts.size() / n];
  return used;
}

inline void writeDiagnoseHeader(std::ostream& csv) {
  csv << "stamp,truth_x,truth_y,truth_theta,truth_road,truth_chamfer,truth_ll,heavy_err_m,heavy_road,heavy_chamfer,"
         "heavy_ll,best_ll,better_share,near_count,near_weight,nearest_m,cmp_err_m,cmp_road,cmp_chamfer,cmp_ll\n";
}

// One row of diagnose.csv: the factors at the truth, at the heaviest particle and at the
// comparison pose (e.g. the online estimate of an earlier run); the share of particles whose
// frame likelihood beats the truth's; particles (count, weight) within 3 m and 0.2 rad of the truth.
inline void writeDiagnoseRow(std::ostream& csv, double stamp, const pf::ParticleFilter& f, const pf::Pose2& truth,
                             const std::vector<Eigen::Vector2f>& top_view, const std::optional<pf::Pose2>& cmp) {
  const std::vector<Eigen::Vector2f> pts = chamferSubsample(f, top_view);
  const pf::Particles& P = f.particles();
  const std::vector<double> w = f.weights();
  const PoseFactors t = poseFactors(f, truth, pts);
  const pf::Pose2 h = P.pose(f.heaviest());
  const PoseFactors hf = poseFactors(f, h, pts);
  double best = -1e300, better = 0.0, near_w = 0.0, nearest = 1e300;
  std::size_t near_n = 0;
  for (std::size_t i = 0; i < P.size(); ++i) {
    const double ll = poseFactors(f, P.pose(i), pts).log_likelihood;
    best = std::max(best, ll);
    if (ll > t.log_likelihood) better += 1.0;
    const double d = std::hypot(P.x[i] - truth.x, P.y[i] - truth.y);
    nearest = std::min(nearest, d);
    if (d < 3.0 && std::abs(std::remainder(P.theta[i] - truth.theta, 2.0 * M_PI)) < 0.2) ++near_n, near_w += w[i];
  }
  csv << std::fixed << stamp << "," << truth.x << "," << truth.y << "," << truth.theta << "," << t.road << ","
      << t.chamfer << "," << t.log_likelihood << "," << std::hypot(h.x - truth.x, h.y - truth.y) << "," << hf.road << ","
      << hf.chamfer << "," << hf.log_likelihood << "," << best << "," << better / static_cast<double>(P.size()) << ","
      << near_n << "," << std::scientific << near_w << std::fixed << "," << nearest;
  if (cmp) {
    const PoseFactors c = poseFactors(f, *cmp, pts);
    csv << "," << std::hypot(cmp->x - truth.x, cmp->y - truth.y) << "," << c.road << "," << c.chamfer << ","
        << c.log_likelihood << "\n";
  } else {
    csv << ",,,,\n";
  }
}

}  // namespace satloc::bench
