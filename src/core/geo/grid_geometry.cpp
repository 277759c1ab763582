#include "satloc/geo/grid_geometry.h"

namespace satloc::geo {

Eigen::Vector2d GridGeometry::pixelToMap(const Eigen::Vector2d& uv) const {
  return {origin.x() + (uv.x() + 0.5) * resolution,
          origin.y() + (height - uv.y() - 0.5) * resolution};
}

Eigen::Vector2d GridGeometry::mapToPixel(const Eigen::Vector2d& xy) const {
  return {(xy.x() - origin.x()) / resolution - 0.5,
          height - (xy.y() - origin.y()) / resolution - 0.5};
}

bool GridGeometry::contains(const Eigen::Vector2d& uv) const {
  return uv.x() >= -0.5 && uv.y() >= -0.5 && uv.x() < width - 0.5 && uv.y() < height - 0.5;
}

}  // namespace satloc::geo
