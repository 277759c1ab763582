#include "satloc/ros/map_server.h"

#include <cv_bridge/cv_bridge.h>
#include <nav_msgs/OccupancyGrid.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/NavSatFix.h>

#include <cstdio>
#include <cstdlib>
#include <stdexcept>

#include "satloc/maps/map_error.h"
#include "satloc/maps/occupancy.h"
#include "satloc/ros/feature_params.h"
#include "satloc/ros/grid_msg.h"

namespace satloc {
namespace {

const char* const kLayers[] = {"satellite", "satellite_features", "satellite_features_distance",
                               "road", "road_likelihood"};

std::string defaultCacheDir() {
  const char* ros_home = std::getenv("ROS_HOME");
  const char* home = std::getenv("HOME");
  const std::string base = ros_home ? ros_home : (home ? std::string(home) + "/.ros" : "");
  return base.empty() ? "" : base + "/satloc/map_cache";
}

/// The map frame's origin as a fix (REP 105's link between `map` and the Earth): what a
/// navsat_transform-style consumer needs to turn map coordinates into WGS84 and back. The
/// origin is a definition, not a measurement: its covariance is zero and marked as known.
sensor_msgs::NavSatFix geoOriginFix(const geo::GeoPoint& origin, const std_msgs::Header& header) {
  sensor_msgs::NavSatFix fix;
  fix.header = header;
  fix.latitude = origin.lat;
  fix.longitude = origin.lon;
  fix.altitude = origin.alt;
  fix.status.status = sensor_msgs::NavSatStatus::STATUS_FIX;
  fix.position_covariance_type = sensor_msgs::NavSatFix::COVARIANCE_TYPE_KNOWN;
  return fix;
}

}  // namespace

MapServer::MapServer(ros::NodeHandle nh, ros::NodeHandle pnh)
    : nh_(nh), pnh_(pnh), updater_(nh, pnh, pnh.getNamespace()) {
  readParameters();
  updater_.setHardwareID("satloc");
  updater_.add("map", this, &MapServer::reportMap);
  diagnostics_timer_ = nh_.createTimer(ros::Duration(1.0), [this](const ros::TimerEvent&) { updater_.update(); });
  for (const char* name : kLayers) {
    layer_pubs_[name] = nh_.advertise<nav_msgs::OccupancyGrid>(std::string("map/") + name, 1, true);
  }
  image_pub_ = nh_.advertise<sensor_msgs::Image>("map/satellite_image", 1, true);
  geo_origin_pub_ = nh_.advertise<sensor_msgs::NavSatFix>("map/geo_origin", 1, true);
  bool from_cache = false;
  publish(maps::loadServedMap(params_.map, params_.load, params_.layers, params_.cache_dir, &from_cache),
          from_cache);
  reload_srv_ = pnh_.advertiseService("reload", &MapServer::reload, this);
}

void MapServer::readParameters() {
  if (!pnh_.getParam("map", params_.map) || params_.map.empty()) {
    throw std::runtime_error("parameter ~map is required: the map bundle folder or its map.yaml");
  }
  pnh_.param("frame_id", params_.frame_id, params_.frame_id);
  pnh_.param("max_image_side", params_.load.max_image_side, params_.load.max_image_side);
  if (params_.load.max_image_side <= 0) throw std::runtime_error("parameter ~max_image_side must be > 0 (pixels)");
  bool use_cache = true;
  pnh_.param("use_cache", use_cache, use_cache);
  pnh_.param("cache_dir", params_.cache_dir, defaultCacheDir());
  if (!use_cache) params_.cache_dir.clear();
  pnh_.param("preview_max_side", params_.preview_max_side, params_.preview_max_side);
  readLayerParameters();
}

void MapServer::readLayerParameters() {
  maps::LayerParams& p = params_.layers;
  readFeatureParams(pnh_, &p.features);
  // The satellite's blur (ground sample distance and optics) lowers the contrast of thin
  // markings against the sharper top view's, so it may have a threshold of its own.
  pnh_.param("features/satellite_tophat_threshold", p.features.tophat_threshold, p.features.tophat_threshold);
  pnh_.param("road_lambda_m", p.road_lambda_m, p.road_lambda_m);
  pnh_.param("road_floor", p.road_floor, p.road_floor);
  pnh_.param("distance_max_m", p.distance_max_m, p.distance_max_m);
  if (p.road_lambda_m <= 0.0) throw std::runtime_error("parameter ~road_lambda_m must be > 0 (metres)");
  if (p.road_floor <= 0.0 || p.road_floor > 1.0) throw std::runtime_error("parameter ~road_floor must be in (0, 1]");
  if (p.distance_max_m <= 0.0) throw std::runtime_error("parameter ~distance_max_m must be > 0 (metres)");
}

void MapServer::publishLayer(const std::string& name, cv::Mat layer, const geo::GridGeometry& grid,
                             const std_msgs::Header& header) {
  int factor = 1;
  const cv::Mat small = params_.preview_max_side > 0 ? maps::previewLayer(layer, params_.preview_max_side, &factor)
                                                     : cv::Mat();
  const nav_msgs::OccupancyGridConstPtr msg = toGridMsg(layer, grid, grid.resolution, header);
  layer.release();  // the message holds the cells now
  layer_pubs_.at(name).publish(msg);
  if (factor <= 1) return;
  auto pub = layer_pubs_.find("preview/" + name);
  if (pub == layer_pubs_.end()) {
    pub = layer_pubs_.emplace("preview/" + name,
                              nh_.advertise<nav_msgs::OccupancyGrid>("map/preview/" + name, 1, true)).first;
  }
  pub->second.publish(toGridMsg(small, grid, grid.resolution * factor, header));
}

void MapServer::publish(maps::ServedMap map, bool from_cache) {
  for (const auto& warning : map.warnings) ROS_WARN("map_server: %s", warning.c_str());
  std_msgs::Header header;
  header.frame_id = params_.frame_id;
  header.stamp = ros::Time::now();
  const bool has_road = map.layers.count("road") > 0;
  // The largest image first, while nothing else is serialized yet; a CvImage is serialized
  // straight from its cv::Mat (no sensor_msgs/Image copy).
  image_pub_.publish(cv_bridge::CvImage(header, "bgr8", map.satellite_image));
  map.satellite_image.release();
  for (auto it = map.layers.begin(); it != map.layers.end(); it = map.layers.erase(it)) {
    publishLayer(it->first, std::move(it->second), map.grid, header);
  }
  geo_origin_pub_.publish(geoOriginFix(map.geo_origin, header));
  char served[256];
  std::snprintf(served, sizeof served, "%dx%d px at %.3f m/px%s", map.grid.width, map.grid.height,
                map.grid.resolution, has_road ? "" : ", no road map");
  served_ = served;
  ROS_INFO("map_server: %s: %dx%d px at %.3f m/px, origin [%.2f, %.2f], geo_origin %.7f %.7f%s%s",
           params_.map.c_str(), map.grid.width, map.grid.height, map.grid.resolution,
           map.grid.origin.x(), map.grid.origin.y(), map.geo_origin.lat, map.geo_origin.lon,
           has_road ? "" : " (no road map)", from_cache ? " (layers from the cache)" : "");
}

bool MapServer::reload(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& response) {
  try {
    bool from_cache = false;
    publish(maps::loadServedMap(params_.map, params_.load, params_.layers, params_.cache_dir, &from_cache),
            from_cache);
    response.success = true;
    response.message = "reloaded " + params_.map;
    reload_error_.clear();
  } catch (const maps::MapError& e) {
    ROS_ERROR("map_server: reload failed, keeping the previous map: %s", e.what());
    response.success = false;
    response.message = e.what();
    reload_error_ = e.what();
  }
  updater_.force_update();
  return true;
}

void MapServer::reportMap(diagnostic_updater::DiagnosticStatusWrapper& status) {
  if (reload_error_.empty()) {
    status.summary(diagnostic_msgs::DiagnosticStatus::OK, "serving " + params_.map);
  } else {
    status.summary(diagnostic_msgs::DiagnosticStatus::WARN, "the last reload failed (the previous map is served): " +
                                                                reload_error_);
  }
  status.add("bundle", params_.map);
  status.add("layers", served_);
}

}  // namespace satloc
