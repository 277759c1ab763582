#include "satloc/ros/map_server.h"

#include <cv_bridge/cv_bridge.h>
#include <nav_msgs/OccupancyGrid.h>
#include <sensor_msgs/Image.h>

#include <stdexcept>

#include "satloc/maps/map_error.h"
#include "satloc/maps/occupancy.h"

namespace satloc {
namespace {

nav_msgs::OccupancyGrid toGrid(const cv::Mat& layer, const geo::GridGeometry& grid,
                               const std_msgs::Header& header) {
  nav_msgs::OccupancyGrid msg;
  msg.header = header;
  msg.info.map_load_time = header.stamp;
  msg.info.resolution = static_cast<float>(grid.resolution);
  msg.info.width = static_cast<uint32_t>(grid.width);
  msg.info.height = static_cast<uint32_t>(grid.height);
  msg.info.origin.position.x = grid.origin.x();
  msg.info.origin.position.y = grid.origin.y();
  msg.info.origin.orientation.w = 1.0;
  msg.data = maps::toOccupancyData(layer);
  return msg;
}

}  // namespace

MapServer::MapServer(ros::NodeHandle nh, ros::NodeHandle pnh) : nh_(nh), pnh_(pnh) {
  readParameters();
  satellite_pub_ = nh_.advertise<nav_msgs::OccupancyGrid>("map/satellite", 1, true);
  road_pub_ = nh_.advertise<nav_msgs::OccupancyGrid>("map/road", 1, true);
  image_pub_ = nh_.advertise<sensor_msgs::Image>("map/satellite_image", 1, true);
  publish(maps::loadMapBundle(params_.map, params_.load));
  reload_srv_ = pnh_.advertiseService("reload", &MapServer::reload, this);
}

void MapServer::readParameters() {
  if (!pnh_.getParam("map", params_.map) || params_.map.empty()) {
    throw std::runtime_error("parameter ~map is required: the map bundle folder or its map.yaml");
  }
  pnh_.param("frame_id", params_.frame_id, params_.frame_id);
  pnh_.param("max_image_side", params_.load.max_image_side, params_.load.max_image_side);
  if (params_.load.max_image_side <= 0) {
    throw std::runtime_error("parameter ~max_image_side must be > 0 (pixels)");
  }
}

void MapServer::publish(const maps::MapBundle& bundle) {
  for (const auto& warning : bundle.warnings) ROS_WARN("map_server: %s", warning.c_str());
  std_msgs::Header header;
  header.frame_id = params_.frame_id;
  header.stamp = ros::Time::now();
  satellite_pub_.publish(toGrid(maps::satelliteIntensityLayer(bundle), bundle.grid, header));
  if (bundle.hasRoad()) road_pub_.publish(toGrid(maps::roadLayer(bundle), bundle.grid, header));
  image_pub_.publish(cv_bridge::CvImage(header, "bgr8", bundle.satellite).toImageMsg());
  ROS_INFO("map_server: %s: %dx%d px at %.3f m/px, origin [%.2f, %.2f], geo_origin %.7f %.7f%s",
           bundle.yaml_path.c_str(), bundle.grid.width, bundle.grid.height, bundle.grid.resolution,
           bundle.grid.origin.x(), bundle.grid.origin.y(), bundle.geo_origin.lat,
           bundle.geo_origin.lon, bundle.hasRoad() ? "" : " (no road map)");
}

bool MapServer::reload(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& response) {
  try {
    publish(maps::loadMapBundle(params_.map, params_.load));
    response.success = true;
    response.message = "reloaded " + params_.map;
  } catch (const maps::MapError& e) {
    ROS_ERROR("map_server: reload failed, keeping the previous map: %s", e.what());
    response.success = false;
    response.message = e.what();
  }
  return true;
}

}  // namespace satloc
