#pragma once
/// @file
/// Resampling: effective sample size, low-variance (systematic) resampling and the KLD
/// bound on the particle count (Fox 2003, as in amcl).

#include <cstdint>
#include <random>
#include <vector>

namespace satloc::pf {

/// Effective sample size 1 / sum(w_i^2) of weights given as logs (normalized internally).
double effectiveSampleSize(const std::vector<double>& log_weight);

/// Normalized weights exp(log_w - logsumexp) and the logsumexp itself (in *log_sum).
std::vector<double> normalizedWeights(const std::vector<double>& log_weight, double* log_sum = nullptr);

/// Low-variance resampling: `count` parent indices, one uniform offset and equal steps over
/// the cumulative weights. Each parent i gets floor or ceil of count * w_i children.
std::vector<int32_t> lowVarianceResample(const std::vector<double>& weights, std::size_t count,
                                         std::mt19937_64& rng);

/// The KLD-sampling bound: the number of particles such that, with probability 1 - delta
/// (z = its upper standard normal quantile), the K-L distance between the sampled and the
/// true posterior stays below `epsilon`, when the samples occupy `k` histogram bins.
double kldParticleCount(std::size_t k, double epsilon, double z);

}  // namespace satloc::pf
