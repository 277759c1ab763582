#include "satloc/geo/local_frame.h"

#include <GeographicLib/Geocentric.hpp>

namespace satloc::geo {

LocalFrame::LocalFrame(const GeoPoint& origin)
    : origin_(origin),
      local_(origin.lat, origin.lon, origin.alt, GeographicLib::Geocentric::WGS84()) {}

Eigen::Vector3d LocalFrame::toMap(const GeoPoint& point) const {
  Eigen::Vector3d xyz;
  local_.Forward(point.lat, point.lon, point.alt, xyz.x(), xyz.y(), xyz.z());
  return xyz;
}

GeoPoint LocalFrame::toGeo(const Eigen::Vector3d& xyz) const {
  GeoPoint point;
  local_.Reverse(xyz.x(), xyz.y(), xyz.z(), point.lat, point.lon, point.alt);
  return point;
}

}  // namespace satloc::geo
