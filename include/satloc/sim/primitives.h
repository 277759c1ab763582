#pragma once
/// @file
/// 3D scenery as simple solids (yawed boxes, vertical cylinders, ellipsoids) with
/// procedural materials: trees are a cylinder trunk and an ellipsoid canopy, buildings and
/// cars are boxes. Ray casting these solids exactly gives exact ground-truth depth.

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace satloc::sim {

enum class Shape : int { kBox = 0, kCylinder = 1, kEllipsoid = 2 };

enum class Material : int {
  kPaint = 0,     ///< car body: flat colour with fine dirt
  kLeaves = 1,    ///< canopy and bushes: high-contrast foliage
  kBark = 2,      ///< trunks
  kFacade = 3,    ///< building walls with windows; the top face is a roof
  kMetal = 4,     ///< poles, guard rails
  kGlass = 5,     ///< car windows
  kRubber = 6,    ///< tyres
  kSign = 7,      ///< sign panels: colour with a white border
};

/// One solid. `centre` is the centre of its bounding box, `half` the half extents along
/// its own axes (a cylinder: radius, radius, half height; an ellipsoid: the radii), `yaw`
/// turns the box about z (counter-clockwise from east).
struct Primitive {
  Shape shape = Shape::kBox;
  Eigen::Vector3d centre{0, 0, 0};
  double yaw = 0.0;
  Eigen::Vector3d half{1, 1, 1};
  Eigen::Vector3f colour{0.5f, 0.5f, 0.5f};
  Material material = Material::kPaint;
  uint32_t seed = 0;
  uint8_t label = 0;  ///< a satloc::sim::Label
  double cos_yaw = 1.0, sin_yaw = 0.0;  ///< cached cos/sin of yaw (set by set_yaw)

  /// Sets yaw and its cached cosine and sine (ray casting needs them for every ray).
  void set_yaw(double y);
};

/// Number of doubles per primitive in the flat array form used by the Python binding:
/// shape, cx, cy, cz, yaw, hx, hy, hz, r, g, b, material, seed, label.
constexpr int kPrimitiveColumns = 14;

/// Builds primitives from a row-major N x kPrimitiveColumns array; throws
/// std::invalid_argument naming the row on an unknown shape or material or a
/// non-positive size.
std::vector<Primitive> primitives_from_rows(const double* rows, int count);

/// Ray (origin o, direction d, any length) against the solid: the smallest t in
/// (t_min, t_max) with o + t d on its surface, and the outward unit normal there.
bool intersect(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_min,
               double t_max, double* t, Eigen::Vector3d* normal);

/// The point `x` in the solid's own frame (centre at 0, axes along the yawed box).
Eigen::Vector3d local_point(const Primitive& p, const Eigen::Vector3d& x);

/// intersect() of the ray whose origin in the solid's frame is `local_origin`
/// (local_point() of the origin): the same result, for rays that share their origin
/// (a view's), whose local origin is found once per solid.
bool intersect_from(const Primitive& p, const Eigen::Vector3d& local_origin, const Eigen::Vector3d& d,
                    double t_min, double t_max, double* t, Eigen::Vector3d* normal);

/// Largest horizontal distance of the solid from its centre (for culling and indexing).
double horizontal_radius(const Primitive& p);

/// Radius of the smallest sphere about the centre that holds the solid (a ray that
/// misses the sphere misses the solid).
double bounding_radius(const Primitive& p);

/// Albedo (linear RGB) of the solid's surface point `x` with normal `n`, filtered to a
/// pixel footprint of `footprint` metres.
Eigen::Vector3f primitive_albedo(const Primitive& p, const Eigen::Vector3d& x, const Eigen::Vector3d& n,
                                 double footprint);

/// primitive_albedo() of `n` surface points at once (solid prims[i], point x[i], normal
/// normal[i], footprint[i]): out[i] gets the same values. The noise of the common
/// materials is evaluated in loops over the points, which the compiler vectorizes.
void primitive_albedo_batch(int n, const Primitive* const* prims, const Eigen::Vector3d* x,
                            const Eigen::Vector3d* normal, const double* footprint, Eigen::Vector3f* out);

}  // namespace satloc::sim
