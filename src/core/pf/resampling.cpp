#include "satloc/pf/resampling.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace satloc::pf {

std::vector<double> normalizedWeights(const std::vector<double>& log_weight, double* log_sum) {
  std::vector<double> w(log_weight.size());
  if (w.empty()) return w;
  const double top = *std::max_element(log_weight.begin(), log_weight.end());
  double sum = 0.0;
  for (std::size_t i = 0; i < w.size(); ++i) sum += (w[i] = std::exp(log_weight[i] - top));
  for (double& wi : w) wi /= sum;
  if (log_sum) *log_sum = top + std::log(sum);
  return w;
}

double effectiveSampleSize(const std::vector<double>& log_weight) {
  const std::vector<double> w = normalizedWeights(log_weight);
  double sq = 0.0;
  for (double wi : w) sq += wi * wi;
  return sq > 0.0 ? 1.0 / sq : 0.0;
}

std::vector<int32_t> lowVarianceResample(const std::vector<double>& weights, std::size_t count,
                                         std::mt19937_64& rng) {
  std::vector<int32_t> parents(count);
  if (weights.empty() || count == 0) return parents;
  double total = 0.0;
  for (double w : weights) total += w;
  const double step = total / static_cast<double>(count);
  double u = std::uniform_real_distribution<double>(0.0, step)(rng);
  double cumulative = weights[0];
  std::size_t i = 0;
  for (std::size_t k = 0; k < count; ++k) {
    while (u > cumulative && i + 1 < weights.size()) cumulative += weights[++i];
    parents[k] = static_cast<int32_t>(i);
    u += step;
  }
  return parents;
}

double kldParticleCount(std::size_t k, double epsilon, double z) {
  if (k <= 1) return 1.0;
  // Wilson-Hilferty approximation of the chi-square quantile (Fox 2003, eq. 12).
  const double km1 = static_cast<double>(k - 1);
  const double a = 2.0 / (9.0 * km1);
  const double b = 1.0 - a + std::sqrt(a) * z;
  return km1 / (2.0 * epsilon) * b * b * b;
}

}  // namespace satloc::pf
