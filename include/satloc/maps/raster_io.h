#pragma once
/// @file
/// Reading map images (PNG, JPEG, GeoTIFF; 1 to 4 bands; 8 or 16 bit) through GDAL, and
/// resampling georeferenced ones onto the local ENU grid of the `map` frame.

#include <opencv2/core.hpp>
#include <optional>
#include <string>

#include "satloc/geo/grid_geometry.h"
#include "satloc/geo/local_frame.h"

namespace satloc::maps {

/// One decoded image.
struct Raster {
  cv::Mat bgr;      ///< CV_8UC3; grey images are replicated to three channels
  cv::Mat valid;    ///< CV_8UC1, 255 where the pixel is known (alpha, nodata and masks applied)
  bool georeferenced = false;  ///< the file carries a geotransform and a CRS
};

/// The local grid a georeferenced image was resampled onto.
struct LocalRaster {
  Raster raster;
  geo::GridGeometry grid;
  geo::GeoPoint geo_origin;
};

/// Decodes an image file. The size is checked from the header before any pixel is read.
/// @throws MapError naming the file: missing, unreadable, corrupt or truncated, over
///         `max_side` pixels a side, or of an unsupported band count or sample type.
Raster readRaster(const std::string& file, int max_side);

/// True if GDAL finds a geotransform and a coordinate system in the file.
bool isGeoreferenced(const std::string& file);

/// Resamples a georeferenced image onto the ENU plane about `geo_origin` (by default the
/// centre of the image's footprint), with square pixels of `resolution` metres. The grid
/// is the footprint's bounding box snapped outward to multiples of the resolution.
/// @throws MapError as readRaster, and if the result would exceed `max_side`.
LocalRaster warpToLocalGrid(const std::string& file, double resolution,
                            const std::optional<geo::GeoPoint>& geo_origin, int max_side);

/// Resamples a georeferenced image onto an existing local grid (e.g. a road mask onto the
/// satellite's grid), with nearest-neighbour sampling.
Raster warpOntoGrid(const std::string& file, const geo::GridGeometry& grid,
                    const geo::GeoPoint& geo_origin, int max_side);

/// The PROJ definition of the local tangent plane at `origin`: the ellipsoidal orthographic
/// projection, whose east/north equal LocalCartesian's for points on the ellipsoid.
std::string localPlaneProj(const geo::GeoPoint& origin);

}  // namespace satloc::maps
