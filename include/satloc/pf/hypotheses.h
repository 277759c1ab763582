#pragma once
/// @file
/// Resampling that keeps several hypotheses alive during global localization. The particles
/// are grouped into hypotheses (connected blobs in x, y and heading); each hypothesis keeps
/// its total weight exactly and at least a floor of particles, so the resampling noise and
/// the sheer number of particles of a heavier hypothesis cannot wipe out a lighter one
/// before the observations have told them apart (a mixture particle filter). A hypothesis
/// whose share falls below `min_share` of the heaviest is dropped.

#include <cstdint>
#include <random>
#include <vector>

#include "satloc/pf/motion.h"

namespace satloc::pf {

struct HypothesisParams {
  bool enabled = false;        ///< off: the ordinary low-variance resampling
  double cell_m = 5.0;         ///< grid cell in x and y that links particles into one hypothesis (m)
  double cell_rad = 0.7854;    ///< heading cell (rad; 45 degrees: 8 cells around the circle)
  int min_particles = 100;     ///< particles each kept hypothesis gets at least
  double min_share = 1.0e-6;   ///< a hypothesis lighter than this share of the heaviest is dropped
  int max_hypotheses = 100;    ///< at most this many (the heaviest) are kept
};

/// @throws std::invalid_argument naming the first parameter out of its range.
void validate(const HypothesisParams& params);

/// The hypothesis of each particle: the connected components of the occupied cells of a
/// (x, y, heading) grid, 26-connected, the heading wrapping around. Labels are 0..count-1.
std::vector<int32_t> labelHypotheses(const Particles& particles, double cell_m, double cell_rad,
                                     int* count);

/// The result of resampleHypotheses.
struct HypothesisResample {
  std::vector<int32_t> parents;     ///< parent index of each child
  std::vector<double> log_weight;   ///< log weight of each child (normalized over all children)
  int hypotheses = 0;               ///< hypotheses kept
};

/// Resamples `count` children from particles with normalized `weights`. Each kept hypothesis
/// (see labelHypotheses) gets max(min_particles, its share of `count`) children, drawn by
/// low-variance resampling among its own particles, each child weighing the hypothesis'
/// weight divided by its child count (the kept weights renormalized). If the floors do not
/// fit in `count`, they shrink to count / hypotheses.
HypothesisResample resampleHypotheses(const Particles& particles, const std::vector<double>& weights,
                                      std::size_t count, const HypothesisParams& params, std::mt19937_64& rng);

}  // namespace satloc::pf
