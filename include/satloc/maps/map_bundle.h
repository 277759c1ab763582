#pragma once
/// @file
/// The map bundle of DESIGN §4: a folder with map.yaml, a satellite image and a road mask.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "satloc/geo/grid_geometry.h"
#include "satloc/geo/local_frame.h"

namespace satloc::maps {

/// Limits applied while loading.
struct MapBundleOptions {
  int max_image_side = 20000;  ///< refuse images with more pixels than this on a side
};

/// A loaded, validated map bundle.
struct MapBundle {
  std::string yaml_path;        ///< the map.yaml it came from
  cv::Mat satellite;            ///< CV_8UC3 BGR orthophoto, row 0 north
  cv::Mat satellite_valid;      ///< CV_8UC1, 255 where the satellite pixel is known
  cv::Mat road;                 ///< CV_8UC1, 255 road, 0 off road; empty when the bundle has none
  cv::Mat road_valid;           ///< CV_8UC1, 255 where the road pixel is known
  geo::GridGeometry grid;       ///< size, resolution and origin, shared by both images
  geo::GeoPoint geo_origin;     ///< WGS84 point of the map frame's origin
  std::vector<std::string> warnings;  ///< non-fatal findings (unknown keys, ignored fields)

  bool hasRoad() const { return !road.empty(); }
};

/// The files a bundle reads: its map.yaml, then the satellite and (if any) road images.
/// @throws MapError for a missing or malformed map.yaml.
std::vector<std::string> bundleFiles(const std::string& path);

/// Loads `path` (a bundle folder or its map.yaml) and validates it.
/// A GeoTIFF satellite with a georeference is resampled onto the ENU grid at `resolution`
/// (then `origin` may be left out); any other image needs `origin` and `geo_origin`.
/// @throws MapError naming the file and field: missing files, corrupt images, sizes that
///         differ, resolution <= 0, images over the size limit, fields of the wrong type.
MapBundle loadMapBundle(const std::string& path, const MapBundleOptions& options = {});

}  // namespace satloc::maps
