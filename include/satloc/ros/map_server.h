#pragma once
/// @file
/// The map_server node: loads a map bundle, builds the paper's layers once (or reads them
/// from a disk cache) and publishes them as latched OccupancyGrids in the `map` frame
/// (DESIGN §3).

#include <diagnostic_updater/diagnostic_updater.h>
#include <ros/ros.h>
#include <std_srvs/Trigger.h>

#include <map>
#include <string>

#include "satloc/maps/layers.h"
#include "satloc/maps/map_bundle.h"
#include "satloc/maps/served_map.h"

namespace satloc {

/// Parameters of map_server, read once at start-up (see config/map_server.yaml).
struct MapServerParams {
  std::string map;                 ///< bundle folder or map.yaml (required)
  std::string frame_id = "map";    ///< frame of the published layers
  std::string cache_dir;           ///< where built layers are cached ("" = no cache)
  int preview_max_side = 2048;     ///< layers larger than this also get a map/preview/ copy (0 = never)
  maps::MapBundleOptions load;     ///< size limits
  maps::LayerParams layers;        ///< thresholding, distance and road likelihood
};

/// Serves `map/satellite`, `map/satellite_features`, `map/satellite_features_distance`,
/// `map/road`, `map/road_likelihood` and `map/satellite_image`, latched; downsampled
/// copies of large layers under `map/preview/`; and the `~reload` service
/// (std_srvs/Trigger), which re-reads the bundle and keeps the old layers if the new
/// bundle is bad.
class MapServer {
 public:
  /// Reads the parameters, loads the bundle and publishes it.
  /// @throws std::runtime_error on a missing or bad parameter, maps::MapError on a bad bundle.
  MapServer(ros::NodeHandle nh, ros::NodeHandle pnh);

 private:
  void readParameters();
  void readLayerParameters();
  /// Publishes `map` and lets each of its images go once published (the latched publishers
  /// keep a serialized copy each: holding the images too would double the peak memory).
  void publish(maps::ServedMap map, bool from_cache);
  void publishLayer(const std::string& name, cv::Mat layer, const geo::GridGeometry& grid,
                    const std_msgs::Header& header);
  bool reload(std_srvs::Trigger::Request& request, std_srvs::Trigger::Response& response);
  /// /diagnostics: the map served (OK), or the last reload's failure (WARN: the old map stays).
  void reportMap(diagnostic_updater::DiagnosticStatusWrapper& status);

  ros::NodeHandle nh_, pnh_;
  diagnostic_updater::Updater updater_;
  ros::Timer diagnostics_timer_;
  std::string served_;         ///< what is served, for /diagnostics
  std::string reload_error_;   ///< the last reload's failure ("" = none since the last success)
  MapServerParams params_;
  std::map<std::string, ros::Publisher> layer_pubs_;
  ros::Publisher image_pub_;
  ros::Publisher geo_origin_pub_;  ///< map/geo_origin: the map frame's origin in WGS84 (latched)
  ros::ServiceServer reload_srv_;
};

}  // namespace satloc
