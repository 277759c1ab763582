#pragma once
/// @file
/// The `map` frame of DESIGN §2: a local ENU tangent plane (x east, y north, z up, metres)
/// fixed at a WGS84 point, as GeographicLib's LocalCartesian defines it.

#include <Eigen/Core>
#include <GeographicLib/LocalCartesian.hpp>

namespace satloc::geo {

/// A WGS84 position: latitude and longitude in degrees, altitude in metres above the ellipsoid.
struct GeoPoint {
  double lat = 0.0;
  double lon = 0.0;
  double alt = 0.0;
};

/// Converts between WGS84 and the local ENU frame about a fixed origin.
class LocalFrame {
 public:
  /// @param origin the WGS84 point that becomes (0, 0, 0) of the frame.
  explicit LocalFrame(const GeoPoint& origin);

  /// WGS84 -> map (x east, y north, z up), in metres.
  Eigen::Vector3d toMap(const GeoPoint& point) const;

  /// map -> WGS84.
  GeoPoint toGeo(const Eigen::Vector3d& xyz) const;

  /// The origin given at construction.
  const GeoPoint& origin() const { return origin_; }

 private:
  GeoPoint origin_;
  GeographicLib::LocalCartesian local_;
};

}  // namespace satloc::geo
