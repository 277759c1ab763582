#pragma once
/// @file
/// Rays against the terrain (satloc::sim::Terrain): one ray by Newton's method, and the
/// rays of an image row, most of them interpolated between exact hits.

#include <Eigen/Core>

#include "satloc/sim/ground.h"

namespace satloc::sim {

/// Where a ray meets the terrain: o + t d, and the terrain gradient there (for the normal).
struct TerrainHit {
  double t = 0.0;
  Eigen::Vector2d g{0.0, 0.0};
  bool hit = false;
};

/// The ray (origin `o`, direction `d` of any length) against the terrain, nearer than
/// `t_max`: the exact plane for flat worlds, Newton's method on hills, started at
/// `t_guess` when it is > 0 (else at the height under the origin). Converged when the
/// point is within `tolerance` metres of the surface (or after a step under 0.1 mm, whose
/// error is far below that).
TerrainHit terrain_hit(const Terrain& terrain, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                       double t_guess, double tolerance = 1e-6);

/// The hits of `n` rays from `o` whose directions `d` change smoothly from one to the next
/// (the pixels of an image row), what terrain_hit() of each ray started from the hits of
/// the two before it gives, with far fewer terrain evaluations on hills: span by span
/// (kTerrainSpan rays), the ray at the span's end is found by Newton's method to 1e-9 m,
/// and the rays between are interpolated (1/t cubic through the span ends so far, exact
/// on a plane; the gradient quadratic) when both ends meet the surface at an angle whose
/// sine exceeds 0.05 and the interpolated point at the span's middle lies within 5e-7 m
/// of the surface; else (near the horizon, across a crest, off the ground) ray by ray.
/// Every hit lies within about 1e-6 m of the surface, as Newton's own do.
void terrain_hits_along(const Terrain& terrain, const Eigen::Vector3d& o, int n, const Eigen::Vector3d* d,
                        double t_max, TerrainHit* out);

/// Rays between exact nodes in terrain_hits_along().
constexpr int kTerrainSpan = 32;

}  // namespace satloc::sim
