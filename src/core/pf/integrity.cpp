#include "satloc/pf/integrity.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <stdexcept>

#include "satloc/pf/trajectory_io.h"

namespace satloc::pf {

void validate(const IntegrityParams& params) {
  if (!(params.spread_gain > 0.0)) throw std::invalid_argument("integrity_spread_gain must be > 0");
  if (!(params.floor_m >= 0.0)) throw std::invalid_argument("integrity_floor_m must be >= 0");
  if (!std::isfinite(params.drop_scale_nats)) throw std::invalid_argument("integrity_drop_scale must be finite");
}

std::vector<double> weightedRadii(const Particles& particles, const std::vector<double>& weights,
                                  const Eigen::Vector2d& center, const std::vector<double>& shares) {
  std::vector<double> radii(shares.size(), 0.0);
  const std::size_t n = std::min(particles.size(), weights.size());
  std::vector<std::pair<double, double>> by_distance;  // (squared distance, weight)
  by_distance.reserve(n);
  double total = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!(weights[i] > 0.0)) continue;
    const double dx = particles.x[i] - center.x(), dy = particles.y[i] - center.y();
    by_distance.emplace_back(dx * dx + dy * dy, weights[i]);
    total += weights[i];
  }
  if (!(total > 0.0)) return radii;
  std::sort(by_distance.begin(), by_distance.end());
  std::vector<std::size_t> order(shares.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return shares[a] < shares[b]; });
  double held = 0.0;
  std::size_t k = 0;
  for (const std::size_t s : order) {
    const double wanted = std::clamp(shares[s], 0.0, 1.0) * total;
    // The smallest radius whose disc holds the share (up to rounding of the sum).
    while (k < by_distance.size() && held + by_distance[k].second < wanted * (1.0 - 1e-12)) {
      held += by_distance[k++].second;
    }
    radii[s] = std::sqrt(by_distance[std::min(k, by_distance.size() - 1)].first);
  }
  return radii;
}

double gaussianRadius(const Eigen::Matrix2d& xy, double p) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eigen(xy);
  const double sigma = std::sqrt(std::max(0.0, eigen.eigenvalues().maxCoeff()));
  return sigma * std::sqrt(-2.0 * std::log(1.0 - std::clamp(p, 0.0, 1.0 - 1e-12)));
}

SpreadRadii spreadRadii(const Particles& particles, const std::vector<double>& weights, const Pose2& pose,
                        const Eigen::Matrix3d& covariance, const IntegrityParams& params) {
  const std::vector<double> cloud = weightedRadii(particles, weights, {pose.x, pose.y}, {0.95, 0.99});
  const Eigen::Matrix2d xy = covariance.topLeftCorner<2, 2>();
  SpreadRadii out;
  out.r95_m = params.spread_gain * std::max(cloud[0], gaussianRadius(xy, 0.95));
  out.r99_m = params.spread_gain * std::max(cloud[1], gaussianRadius(xy, 0.99));
  return out;
}

Integrity protection(double stamp, const SpreadRadii& spread, bool lost, double drop, const IntegrityParams& params) {
  const double widen = params.drop_scale_nats > 0.0 ? 1.0 + std::max(0.0, drop) / params.drop_scale_nats : 1.0;
  Integrity out;
  out.stamp = stamp;
  out.lost = lost;
  out.radius95_m = std::max(params.floor_m, widen * spread.r95_m);
  out.radius99_m = std::max(out.radius95_m, std::max(params.floor_m, widen * spread.r99_m));
  return out;
}

Eigen::Matrix3d protectedCovariance(const Eigen::Matrix3d& covariance, double radius95_m) {
  const double wanted_sigma = radius95_m / std::sqrt(-2.0 * std::log(0.05));
  const Eigen::Matrix2d xy = covariance.topLeftCorner<2, 2>();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eigen(xy);
  const double largest = std::max(0.0, eigen.eigenvalues().maxCoeff());
  Eigen::Matrix3d out = covariance;
  const double add = wanted_sigma * wanted_sigma - largest;
  if (add > 0.0) out.topLeftCorner<2, 2>() += add * Eigen::Matrix2d::Identity();
  return out;
}

void writeIntegrityCsv(const std::string& path, const std::vector<Integrity>& rows) {
  std::string text = "stamp,lost,radius95_m,radius99_m\n";
  char line[128];
  for (const Integrity& r : rows) {
    std::snprintf(line, sizeof line, "%.6f,%d,%.3f,%.3f\n", r.stamp, r.lost ? 1 : 0, r.radius95_m, r.radius99_m);
    text += line;
  }
  writeFileAtomic(path, text);
}

}  // namespace satloc::pf
