#pragma once
/// @file
/// The sun of a simulated world and the shadows that the solids (buildings, trees, poles,
/// signs, guard rails, cars) cast on the ground and on each other.
///
/// A shadow is an exact ray test from the shaded point toward the sun against the solids
/// that can lie on that ray. Those are found in a 2D grid laid on the ground, built once
/// per sun (per scene, and per frame for the moving cars): each solid is listed in the
/// cells of its shadow's footprint, the capsule that its bounding circle sweeps away from
/// the sun for as far as a ray from the ground there can still reach the solid's top
/// (terrain heights included). Most ground points (open road, fields) fall in an empty
/// cell and cost one lookup; the others test one to a few solids, each first against its
/// bounding sphere. Exact tests, rather than a shadow map, keep shadow edges sharp at the
/// centimetre footprints of the near road and exact in the known-answer tests.

#include <Eigen/Core>
#include <algorithm>
#include <vector>

#include "satloc/sim/ground.h"
#include "satloc/sim/primitives.h"

namespace satloc::sim {

/// The light of a scene: the sun (direct light, 0.78 at normal incidence) and the sky.
struct Lighting {
  double sun_azimuth_rad = 0.8;    ///< direction toward the sun: from east, counter-clockwise
  double sun_elevation_rad = 0.9;  ///< above the horizon, (0, pi/2]
  double ambient = 0.42;           ///< sky light on an upward face
  bool shadows = true;             ///< solids cast shadows

  /// Unit vector toward the sun in the map frame.
  Eigen::Vector3d sun_direction() const;
};

/// Lit colour of a surface of `albedo` and unit normal `n`: sky light, weaker on faces
/// turned away from the zenith, plus the sun where `lit` (1 in the sun, 0 in shadow).
inline Eigen::Vector3f shade_surface(const Eigen::Vector3f& albedo, const Eigen::Vector3d& n,
                                     const Eigen::Vector3d& sun, double ambient, float lit) {
  const double direct = std::max(0.0, n.dot(sun)) * lit;
  const double sky = ambient * (0.75 + 0.25 * n.z());
  return albedo * static_cast<float>(sky + 0.78 * direct);
}

/// The solids that may shadow each point, by ground cell (see the file comment). Holds
/// pointers into the solids it was built from: they must outlive it, unmoved.
class ShadowCasters {
 public:
  ShadowCasters() = default;
  /// `sun`: unit vector toward the sun, z > 0.
  ShadowCasters(const std::vector<Primitive>& solids, const Terrain& terrain, const Eigen::Vector3d& sun);

  /// True when the ray from `x` toward the sun meets one of the solids other than `self`
  /// (the solid that `x` lies on, or nullptr for the ground).
  bool blocked(const Eigen::Vector3d& x, const Primitive* self) const {
    if (start_.empty()) return false;
    const double fx = (x.x() - x0_) * inv_cell_, fy = (x.y() - y0_) * inv_cell_;
    if (!(fx >= 0.0 && fy >= 0.0 && fx < nx_ && fy < ny_)) return false;
    const size_t cell = static_cast<size_t>(fy) * static_cast<size_t>(nx_) + static_cast<size_t>(fx);
    const int begin = start_[cell], end = start_[cell + 1];
    return begin != end && blocked_in(x, self, begin, end);
  }

  /// Entries of the grid (a solid once per cell it is listed in).
  size_t entries() const { return casters_.size(); }
  double cell_size() const { return cell_; }

 private:
  bool blocked_in(const Eigen::Vector3d& x, const Primitive* self, int begin, int end) const;

  struct Caster {
    Eigen::Vector3d centre;
    double radius2;  ///< squared radius of the bounding sphere (a ray that misses it misses the solid)
    const Primitive* p;
  };
  Eigen::Vector3d sun_{0, 0, 1};
  double cell_ = 2.0, inv_cell_ = 0.5, x0_ = 0.0, y0_ = 0.0;
  int nx_ = 0, ny_ = 0;
  std::vector<int> start_;  ///< per cell (row-major, nx_ by ny_), then one past the last: its entries
  std::vector<Caster> casters_;
};

/// The shadow casters of one render: the scene's static solids and the objects of the
/// instant (moving cars, a capture's cars). Null members cast nothing.
struct Shadows {
  const ShadowCasters* statics = nullptr;
  const ShadowCasters* dynamic = nullptr;

  /// 1 when `x` (on solid `self`, or the ground when nullptr) sees the sun, else 0.
  float lit(const Eigen::Vector3d& x, const Primitive* self) const {
    if (statics && statics->blocked(x, self)) return 0.0f;
    if (dynamic && dynamic->blocked(x, self)) return 0.0f;
    return 1.0f;
  }
};

}  // namespace satloc::sim
