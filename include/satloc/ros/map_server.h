#pragma once
/// @file
/// The map_server node: loads a map bundle and publishes its layers as latched
/// OccupancyGrids in the `map` frame (DESIGN §3).

#include <ros/ros.h>
#include <std_srvs/Trigger.h>

#include <string>

#include "satloc/maps/map_bundle.h"

namespace satloc {

/// Parameters of map_server, read once at start-up (see config/map_server.yaml).
struct MapServerParams {
  std::string map;                 ///< bundle folder or map.yaml (required)
  std::string frame_id = "map";    ///< frame of the published layers
  maps::MapBundleOptions load;     ///< size limits
};

/// Serves `map/satellite`, `map/road` and `map/satellite_image`, latched, and the
/// `~reload` service (std_srvs/Trigger), which re-reads the bundle and keeps the old
/// layers if the new bundle is bad.
class MapServer {
 public:
  /// Reads the parameters, loads the bundle and publishes it.
  /// @throws std::runtime_error on a missing parameter or a bad bundle.
  MapServer(ros::NodeHandle nh, ros::NodeHandle pnh);

 private:
  void readParameters();
  void publish(const maps::MapBundle& bundle);
  bool reload(std_srvs::Trigger::Request& request, std_srvs::Trigger::Response& response);

  ros::NodeHandle nh_, pnh_;
  MapServerParams params_;
  ros::Publisher satellite_pub_, road_pub_, image_pub_;
  ros::ServiceServer reload_srv_;
};

}  // namespace satloc
