#pragma once
/// @file
/// Pixel <-> map coordinates of a north-up raster, with the ROS map_server conventions.

#include <Eigen/Core>

namespace satloc::geo {

/// The geometry of a north-up image laid on the `map` plane.
///
/// Pixel coordinates (u, v) are continuous, with the centre of column c, row r at (c, r)
/// and row 0 at the top (north) of the image, as in OpenCV. `origin` is the map position
/// of the lower-left corner of the lower-left pixel, as in map_server's YAML; so
/// x = x0 + (u + 0.5) res and y = y0 + (height - v - 0.5) res.
struct GridGeometry {
  int width = 0;                              ///< columns
  int height = 0;                             ///< rows
  double resolution = 0.0;                    ///< metres per pixel, > 0
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();  ///< map x, y of the lower-left corner (m)

  /// Image pixel (u, v) -> map (x, y).
  Eigen::Vector2d pixelToMap(const Eigen::Vector2d& uv) const;

  /// Map (x, y) -> image pixel (u, v); the inverse of pixelToMap.
  Eigen::Vector2d mapToPixel(const Eigen::Vector2d& xy) const;

  /// True if the pixel (u, v) lies inside the image (pixel areas included).
  bool contains(const Eigen::Vector2d& uv) const;

  /// Width and height in metres.
  Eigen::Vector2d sizeMetres() const { return {width * resolution, height * resolution}; }
};

}  // namespace satloc::geo
