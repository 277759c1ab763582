#include "satloc/sim/shadows.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace satloc::sim {

using Eigen::Vector2d;
using Eigen::Vector3d;

Vector3d Lighting::sun_direction() const {
  return Vector3d(std::cos(sun_elevation_rad) * std::cos(sun_azimuth_rad),
                  std::cos(sun_elevation_rad) * std::sin(sun_azimuth_rad), std::sin(sun_elevation_rad));
}

namespace {

/// The ground footprint of a solid's shadow: the points within `radius` of the segment
/// from `a` (under the solid) to `b` (away from the sun).
struct Capsule {
  Vector2d a, b;
  double radius;
};

/// Lowest ground near (x, y): the least height of a 3 x 3 stencil `reach` metres wide,
/// less a metre for what the stencil misses between its points (hills of 200 m or more
/// bend by well under that over 20 m).
double lowest_ground(const Terrain& terrain, double x, double y, double reach) {
  if (terrain.flat()) return 0.0;
  double low = std::numeric_limits<double>::infinity();
  for (int i = -1; i <= 1; ++i)
    for (int j = -1; j <= 1; ++j) low = std::min(low, terrain.height(x + i * reach, y + j * reach));
  return low - 1.0;
}

/// How far from the solid, away from the sun, a ground point can still be shadowed by it:
/// the ray from a point `s` metres away rises by s tan(elevation) before it reaches the
/// solid's near side (s - r), so the march stops where that is above the solid's top.
/// Beyond a slope steeper than the sun the ground faces away from it: unlit anyway.
Capsule shadow_footprint(const Primitive& p, const Terrain& terrain, const Vector2d& away, double tan_e,
                         double cell) {
  const double r = horizontal_radius(p) + 0.05;
  const double top = p.centre.z() + p.half.z();
  const Vector2d c = p.centre.head<2>();
  constexpr double kStep = 1.0, kFar = 3000.0;
  double s = 0.0;
  if (away.squaredNorm() > 0.0) {
    while (s < kFar) {
      const Vector2d q = c + (s + kStep) * away;
      const double ground = lowest_ground(terrain, q.x(), q.y(), r + cell);
      if (ground + std::max(0.0, s + kStep - r) * tan_e > top) break;
      s += kStep;
    }
    s += kStep;  // the last step's points may still be reached
  }
  return {c, c + s * away, r};
}

double segment_distance(const Vector2d& p, const Capsule& k) {
  const Vector2d ab = k.b - k.a;
  const double len2 = ab.squaredNorm();
  const double f = len2 > 0.0 ? std::clamp((p - k.a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (p - (k.a + f * ab)).norm();
}

}  // namespace

ShadowCasters::ShadowCasters(const std::vector<Primitive>& solids, const Terrain& terrain, const Vector3d& sun)
    : sun_(sun.normalized()) {
  if (solids.empty()) return;
  const double horizontal = std::hypot(sun_.x(), sun_.y());
  const Vector2d away = horizontal > 1e-9 ? Vector2d(-sun_.x() / horizontal, -sun_.y() / horizontal) : Vector2d(0, 0);
  const double tan_e = horizontal > 1e-9 ? sun_.z() / horizontal : std::numeric_limits<double>::infinity();
  std::vector<Capsule> caps;
  caps.reserve(solids.size());
  Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
  for (const Primitive& p : solids) {
    caps.push_back(shadow_footprint(p, terrain, away, tan_e, cell_));
    const Capsule& k = caps.back();
    lo = lo.cwiseMin(k.a.cwiseMin(k.b) - Vector2d::Constant(k.radius));
    hi = hi.cwiseMax(k.a.cwiseMax(k.b) + Vector2d::Constant(k.radius));
  }
  // 2 m cells, coarser where the area would need more than 8 M of them (32 MB of offsets).
  const double area = (hi.x() - lo.x() + 1.0) * (hi.y() - lo.y() + 1.0);
  cell_ = std::max(2.0, std::sqrt(area / 8e6));
  inv_cell_ = 1.0 / cell_;
  x0_ = lo.x() - cell_;
  y0_ = lo.y() - cell_;
  nx_ = static_cast<int>((hi.x() - x0_) * inv_cell_) + 2;
  ny_ = static_cast<int>((hi.y() - y0_) * inv_cell_) + 2;
  // Two passes over the cells of each capsule (count, then fill): the compressed rows of
  // a sparse grid, contiguous per cell for the lookups.
  std::vector<int> count(static_cast<size_t>(nx_) * ny_ + 1, 0);
  const double half_diagonal = cell_ * std::sqrt(0.5);
  auto for_cells = [&](const Capsule& k, auto&& f) {
    const Vector2d a = k.a.cwiseMin(k.b) - Vector2d::Constant(k.radius);
    const Vector2d b = k.a.cwiseMax(k.b) + Vector2d::Constant(k.radius);
    const int i0 = static_cast<int>((a.x() - x0_) * inv_cell_), i1 = static_cast<int>((b.x() - x0_) * inv_cell_);
    const int j0 = static_cast<int>((a.y() - y0_) * inv_cell_), j1 = static_cast<int>((b.y() - y0_) * inv_cell_);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) {
        const Vector2d centre(x0_ + (i + 0.5) * cell_, y0_ + (j + 0.5) * cell_);
        if (segment_distance(centre, k) <= k.radius + half_diagonal) f(static_cast<size_t>(j) * nx_ + i);
      }
  };
  for (const Capsule& k : caps) for_cells(k, [&](size_t cell) { ++count[cell]; });
  start_.assign(count.size(), 0);
  for (size_t i = 1; i < count.size(); ++i) start_[i] = start_[i - 1] + count[i - 1];
  casters_.resize(static_cast<size_t>(start_.back()));
  std::vector<int> fill(start_.begin(), start_.end() - 1);
  for (size_t n = 0; n < solids.size(); ++n) {
    const Primitive& p = solids[n];
    const double radius = bounding_radius(p) * (1.0 + 1e-6) + 1e-4;
    const Caster c{p.centre, radius * radius, &p};
    for_cells(caps[n], [&](size_t cell) { casters_[static_cast<size_t>(fill[cell]++)] = c; });
  }
}

bool ShadowCasters::blocked_in(const Vector3d& x, const Primitive* self, int begin, int end) const {
  for (int k = begin; k < end; ++k) {
    const Caster& c = casters_[static_cast<size_t>(k)];
    if (c.p == self) continue;  // convex: a lit face never sees its own solid
    const Vector3d oc = c.centre - x;
    const double along = oc.dot(sun_);
    const double oc2 = oc.squaredNorm();
    if (oc2 - along * along > c.radius2) continue;  // the ray passes beside the sphere
    if (along < 0.0 && oc2 > c.radius2) continue;   // the sphere is behind the point
    double t;
    Vector3d n;
    if (intersect(*c.p, x, sun_, 1e-4, std::numeric_limits<double>::infinity(), &t, &n)) return true;
  }
  return false;
}

}  // namespace satloc::sim
