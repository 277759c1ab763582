#pragma once
/// @file
/// Everything map_server publishes, encoded once as OccupancyGrid cell values, and its
/// disk cache: a bundle's layers are built once and then reloaded from a cache file whose
/// name is a hash of the inputs and the parameters.

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "satloc/maps/layers.h"
#include "satloc/maps/map_bundle.h"

namespace satloc::maps {

/// The layers of DESIGN §3 as CV_8SC1 cell values in image row order (0-100, -1 unknown):
/// satellite, satellite_features, satellite_features_distance (0 = on a feature, 100 =
/// distance_max_m or more), road and road_likelihood (100 x I_RD) when there is a road;
/// plus the colour satellite image.
struct ServedMap {
  geo::GridGeometry grid;
  geo::GeoPoint geo_origin;
  cv::Mat satellite_image;                 ///< CV_8UC3 BGR
  std::map<std::string, cv::Mat> layers;   ///< by topic name below map/
  std::vector<std::string> warnings;       ///< from loading the bundle
};

/// Builds the served layers of a loaded bundle.
ServedMap buildServedMap(const MapBundle& bundle, const LayerParams& params);

/// Loads the bundle at `path` and builds its layers, or reads them from `cache_dir` when
/// a cache file for the same inputs and parameters exists (an empty `cache_dir` disables
/// the cache). A new result is written to the cache atomically; a cache that cannot be
/// read or written only adds a warning.
/// @throws MapError as loadMapBundle.
ServedMap loadServedMap(const std::string& path, const MapBundleOptions& options,
                        const LayerParams& params, const std::string& cache_dir,
                        bool* from_cache = nullptr);

/// The cache key: a hash of the bundle's files (path, size, modification time, and the
/// YAML's text) and of every parameter.
std::string servedMapKey(const std::string& path, const MapBundleOptions& options,
                         const LayerParams& params);

/// Writes / reads a served map as one binary file (the write goes through a temporary
/// file and a rename). Reading returns nothing for a missing, foreign or damaged file.
bool writeServedMap(const std::string& file, const ServedMap& map);
std::optional<ServedMap> readServedMap(const std::string& file);

/// A copy of `layer` shrunk by an integer factor so that no side exceeds `max_side`
/// (area averaging; cells that average below 0 are unknown). The image is first cropped to
/// whole blocks at its top and right, so the grid origin stays. The factor is returned.
cv::Mat previewLayer(const cv::Mat& layer, int max_side, int* factor);

}  // namespace satloc::maps
