#pragma once
/// @file
/// The ground of a simulated world: terrain height (smooth hills) and the procedural
/// albedo (asphalt, paint, curbs, sidewalks, gravel, grass, dirt), continuous in world
/// coordinates with detail down to about 2 cm.

#include <Eigen/Core>
#include <cstdint>

#include "satloc/sim/road_network.h"

namespace satloc::sim {

/// Per-pixel semantic label written beside the ground-truth disparity.
enum Label : uint8_t {
  kLabelOther = 0,   ///< static scenery, roadside ground
  kLabelRoad = 1,    ///< road surface (asphalt)
  kLabelMoving = 2,  ///< a moving object (traffic)
  kLabelSky = 3,     ///< no surface (no ground truth)
};

/// Smooth hills: a sum of three plane waves of random direction (from the seed).
class Terrain {
 public:
  Terrain() = default;
  /// @param amplitude_m peak height (0 gives a flat plane z = 0)
  /// @param wavelength_m typical hill size
  Terrain(double amplitude_m, double wavelength_m, uint32_t seed);

  /// Height of the ground at (x, y), metres.
  double height(double x, double y) const;
  /// Gradient (dz/dx, dz/dy) at (x, y).
  Eigen::Vector2d gradient(double x, double y) const;
  /// Height and gradient in one pass (the ray caster needs both at every step).
  double height_gradient(double x, double y, Eigen::Vector2d* gradient) const;
  bool flat() const { return amplitude_ == 0.0; }

 private:
  double amplitude_ = 0.0;
  Eigen::Vector2d k_[3];
  double phase_[3] = {0, 0, 0};
  double weight_[3] = {0, 0, 0};
};

/// Colour (linear RGB in [0, 1]) and label of a ground point.
struct SurfaceSample {
  Eigen::Vector3f albedo{0.f, 0.f, 0.f};
  uint8_t label = kLabelOther;
};

/// Procedural albedo of the ground point (x, y) seen through a pixel of `footprint`
/// metres; `seed` varies the textures between worlds.
SurfaceSample ground_albedo(const RoadNetwork& roads, double x, double y, double footprint,
                            uint32_t seed);

/// ground_albedo() of `n` points at once: out[i] = ground_albedo(roads, x[i], y[i],
/// footprint[i], seed), the same values. The texture noise of many points is evaluated in
/// loops over them, which the compiler vectorizes (the renderer's hot path).
void ground_albedo_batch(const RoadNetwork& roads, int n, const double* x, const double* y, const double* footprint,
                         uint32_t seed, SurfaceSample* out);

}  // namespace satloc::sim
