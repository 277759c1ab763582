#include "satloc/ros/cloud_mapper.h"

#include <cv_bridge/cv_bridge.h>
#include <sensor_msgs/point_cloud2_iterator.h>
#include <tf2_eigen/tf2_eigen.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>

#include "satloc/mapping/cloud_io.h"
#include "satloc/ros/cloud_msg.h"
#include "satloc/ros/diagnostics.h"

namespace satloc {

CloudMapper::CloudMapper(ros::NodeHandle nh, ros::NodeHandle pnh)
    : nh_(nh), pnh_(pnh), tf_listener_(tf_buffer_) {
  readParameters();
  diagnostics_ = std::make_unique<InputDiagnostics>(nh_, pnh_, "stereo/points2");
  map_ = mapping::CloudMap(params_.map);
  cloud_pub_ = nh_.advertise<sensor_msgs::PointCloud2>("map/cloud", 1);
  overlay_pub_ = nh_.advertise<sensor_msgs::Image>("map/overlay", 1);
  info_pub_ = nh_.advertise<diagnostic_msgs::DiagnosticArray>("cloud_mapper/info", 10);
  cloud_sub_ = nh_.subscribe("stereo/points2", 5, &CloudMapper::onCloud, this);
  grid_sub_ = nh_.subscribe("map/satellite", 1, &CloudMapper::onSatelliteGrid, this);
  image_sub_ = nh_.subscribe("map/satellite_image", 1, &CloudMapper::onSatelliteImage, this);
  save_srv_ = pnh_.advertiseService("save", &CloudMapper::save, this);
  ROS_INFO("cloud_mapper: %.3f m cells, overlay at %.3f m/px, waiting for %s and %s", params_.map.cell_size,
           params_.overlay.resolution, cloud_sub_.getTopic().c_str(), grid_sub_.getTopic().c_str());
}

void CloudMapper::readParameters() {
  CloudMapperParams& p = params_;
  mapping::CloudMapParams& m = p.map;
  mapping::OverlayParams& o = p.overlay;
  pnh_.param("cell_size", m.cell_size, m.cell_size);
  pnh_.param("z_tolerance", m.z_tolerance, m.z_tolerance);
  pnh_.param("max_clusters_per_cell", m.max_clusters_per_cell, m.max_clusters_per_cell);
  int max_clusters = static_cast<int>(m.max_clusters);
  pnh_.param("max_clusters", max_clusters, max_clusters);
  if (max_clusters < 1) throw std::runtime_error("parameter " + pnh_.resolveName("max_clusters") + " must be >= 1");
  m.max_clusters = static_cast<size_t>(max_clusters);
  pnh_.param("max_range_m", m.max_range_m, m.max_range_m);
  // A count parameter of at least `min` (ROS parameters are signed ints).
  auto count = [this](const char* name, uint32_t* v, int min) {
    int value = static_cast<int>(*v);
    pnh_.param(name, value, value);
    if (value < min)
      throw std::runtime_error("parameter " + pnh_.resolveName(name) + " must be >= " + std::to_string(min));
    *v = static_cast<uint32_t>(value);
  };
  count("min_cluster_points", &m.min_cluster_points, 1);
  count("min_cluster_frames", &m.min_cluster_frames, 1);
  pnh_.param("range_weight_power", m.range_weight_power, m.range_weight_power);
  pnh_.param("merge_range_m", m.merge_range_m, m.merge_range_m);
  pnh_.param("drop_passed_objects", m.drop_passed_objects, m.drop_passed_objects);
  pnh_.param("drop_floating_transients", m.drop_floating_transients, m.drop_floating_transients);
  pnh_.param("transient_height_m", m.transient_height_m, m.transient_height_m);
  pnh_.param("transient_radius_m", m.transient_radius_m, m.transient_radius_m);
  pnh_.param("point_spacing_m", m.point_spacing_m, m.point_spacing_m);
  pnh_.param("overlay_resolution", o.resolution, o.resolution);
  pnh_.param("overlay_max_range_m", o.max_range_m, o.max_range_m);
  pnh_.param("overlay_max_height_m", o.max_height_m, o.max_height_m);
  pnh_.param("overlay_alpha", o.alpha, o.alpha);
  pnh_.param("overlay_margin_m", o.margin_m, o.margin_m);
  int max_tiles = static_cast<int>(o.max_tiles);
  pnh_.param("overlay_max_tiles", max_tiles, max_tiles);
  if (max_tiles < 1) throw std::runtime_error("parameter " + pnh_.resolveName("overlay_max_tiles") + " must be >= 1");
  o.max_tiles = static_cast<size_t>(max_tiles);
  pnh_.param("map_frame", p.map_frame, p.map_frame);
  pnh_.param("base_frame", p.base_frame, p.base_frame);
  pnh_.param("tf_timeout", p.tf_timeout, p.tf_timeout);
  pnh_.param("publish_period", p.publish_period, p.publish_period);
  pnh_.param("overlay_window_m", p.overlay_window_m, p.overlay_window_m);
  pnh_.param("save_dir", p.save_dir, p.save_dir);
  if (p.map_frame.empty() || p.base_frame.empty())
    throw std::runtime_error("parameters " + pnh_.resolveName("map_frame") + " and " + pnh_.resolveName("base_frame") +
                             " must not be empty");
  if (!(p.tf_timeout >= 0.0)) throw std::runtime_error("parameter " + pnh_.resolveName("tf_timeout") + " must be >= 0 s");
  if (!(p.publish_period > 0.0))
    throw std::runtime_error("parameter " + pnh_.resolveName("publish_period") + " must be > 0 s");
  if (!(p.overlay_window_m > 0.0))
    throw std::runtime_error("parameter " + pnh_.resolveName("overlay_window_m") + " must be > 0 m");
  if (p.save_dir.empty()) throw std::runtime_error("parameter " + pnh_.resolveName("save_dir") + " must not be empty");
  try {
    m.validate();
    o.validate();
  } catch (const mapping::MappingError& e) {
    throw std::runtime_error(std::string(e.what()) + " (in " + pnh_.getNamespace() + ")");
  }
}

void CloudMapper::onSatelliteGrid(const nav_msgs::OccupancyGridConstPtr& msg) {
  std::lock_guard<std::mutex> lock(mutex_);
  geo::GridGeometry grid;
  grid.width = static_cast<int>(msg->info.width);
  grid.height = static_cast<int>(msg->info.height);
  grid.resolution = msg->info.resolution;
  grid.origin = {msg->info.origin.position.x, msg->info.origin.position.y};
  if (canvas_ && satellite_grid_.width == grid.width && satellite_grid_.height == grid.height &&
      satellite_grid_.resolution == grid.resolution && satellite_grid_.origin == grid.origin)
    return;  // the same map again (a latched republish): keep the overlay
  satellite_grid_ = grid;
  try {
    canvas_ = std::make_unique<mapping::OverlayCanvas>(grid, params_.overlay);
    ROS_INFO("cloud_mapper: overlay canvas %dx%d px at %.3f m over %s", canvas_->grid().width, canvas_->grid().height,
             canvas_->grid().resolution, grid_sub_.getTopic().c_str());
  } catch (const mapping::MappingError& e) {
    ROS_ERROR("cloud_mapper: %s: %s; no overlay", grid_sub_.getTopic().c_str(), e.what());
  }
}

void CloudMapper::onSatelliteImage(const sensor_msgs::ImageConstPtr& msg) {
  std::lock_guard<std::mutex> lock(mutex_);
  try {
    satellite_bgr_ = cv_bridge::toCvCopy(msg, "bgr8")->image;
  } catch (const cv_bridge::Exception& e) {
    ROS_ERROR("cloud_mapper: %s: %s; the overlay is blended over black", image_sub_.getTopic().c_str(), e.what());
  }
}

cv::Mat CloudMapper::satelliteOrBlack() {
  if (satellite_bgr_.cols == satellite_grid_.width && satellite_bgr_.rows == satellite_grid_.height) return satellite_bgr_;
  ROS_WARN_THROTTLE(10.0, "cloud_mapper: %s is missing or not the size of %s; the overlay is blended over black",
                    image_sub_.getTopic().c_str(), grid_sub_.getTopic().c_str());
  return cv::Mat::zeros(satellite_grid_.height, satellite_grid_.width, CV_8UC3);
}

std::optional<Eigen::Isometry3d> CloudMapper::lookup(const std::string& source, const ros::Time& stamp,
                                                     std::string* error) {
  try {
    return tf2::transformToEigen(
        tf_buffer_.lookupTransform(params_.map_frame, source, stamp, ros::Duration(params_.tf_timeout)));
  } catch (const tf2::TransformException& e) {
    char at[64];
    std::snprintf(at, sizeof(at), " at %.3f: ", stamp.toSec());
    *error = "no tf " + params_.map_frame + " <- " + source + at + e.what();
    return std::nullopt;
  }
}

void CloudMapper::onCloud(const sensor_msgs::PointCloud2ConstPtr& msg) {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::string topic = cloud_sub_.getTopic();
  diagnostics_->received(msg->header.stamp);
  if (msg->header.frame_id.empty()) return refuse(topic + " has an empty frame_id");
  stereo::PointCloud cloud;
  try {
    cloud = fromPointCloud2(*msg);
  } catch (const std::exception& e) {
    return refuse(topic + " " + e.what());
  }
  std::string error;
  const auto map_T_cloud = lookup(msg->header.frame_id, msg->header.stamp, &error);
  const auto map_T_base = map_T_cloud ? lookup(params_.base_frame, msg->header.stamp, &error) : std::nullopt;
  if (!map_T_cloud || !map_T_base) return refuse(topic + ": " + error);
  const auto t0 = std::chrono::steady_clock::now();
  mapping::thinCloud(cloud, params_.map.point_spacing_m, &thin_);
  const mapping::InsertCounts counts = map_.insert(thin_.cloud, *map_T_cloud, &thin_.weight);
  if (canvas_) canvas_->paste(thin_.cloud, *map_T_cloud, *map_T_base);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (cloud.size() == 0) ROS_WARN_THROTTLE(5.0, "cloud_mapper: %s: an empty cloud", topic.c_str());
  if (counts.invalid > 0)
    ROS_WARN_THROTTLE(5.0, "cloud_mapper: %s: %zu of %zu points are NaN, infinite or absurdly far; skipped",
                      topic.c_str(), counts.invalid, cloud.size());
  if (counts.dropped > 0)
    ROS_WARN_THROTTLE(5.0, "cloud_mapper: the map holds ~max_clusters (%zu) clusters; %zu new points dropped",
                      params_.map.max_clusters, counts.dropped);
  if (!canvas_) ROS_WARN_THROTTLE(10.0, "cloud_mapper: no %s yet; the overlay waits for it", grid_sub_.getTopic().c_str());
  publishInfo(msg->header.stamp, ms, counts);
  publishThrottled(msg->header.stamp, *map_T_base);
  diagnostics_->processed();
}

void CloudMapper::refuse(const std::string& why) {
  ++skipped_clouds_;
  if (diagnostics_->rejected(why)) ROS_ERROR("cloud_mapper: %s; cloud skipped", why.c_str());
}

void CloudMapper::publishThrottled(const ros::Time& stamp, const Eigen::Isometry3d& map_T_base) {
  // Stamps, not the wall clock: a bag played faster or in lockstep publishes per drive time.
  if (!last_publish_.isZero() && stamp >= last_publish_ && (stamp - last_publish_).toSec() < params_.publish_period)
    return;
  last_publish_ = stamp;
  if (cloud_pub_.getNumSubscribers() > 0) publishCloud(stamp);
  if (canvas_ && overlay_pub_.getNumSubscribers() > 0) publishOverlay(stamp, map_T_base);
}

void CloudMapper::publishCloud(const ros::Time& stamp) {
  sensor_msgs::PointCloud2 msg;
  msg.header.stamp = stamp;
  msg.header.frame_id = params_.map_frame;
  sensor_msgs::PointCloud2Modifier modifier(msg);
  modifier.setPointCloud2Fields(5, "x", 1, sensor_msgs::PointField::FLOAT32, "y", 1, sensor_msgs::PointField::FLOAT32,
                                "z", 1, sensor_msgs::PointField::FLOAT32, "rgb", 1, sensor_msgs::PointField::FLOAT32,
                                "count", 1, sensor_msgs::PointField::UINT32);
  size_t n = 0;  // the exported clusters (the export filter leaves out outliers)
  map_.forEachCell([&n](int64_t, int64_t, const mapping::MapPoint*, int k) { n += static_cast<size_t>(k); });
  modifier.resize(n);
  msg.is_dense = true;
  sensor_msgs::PointCloud2Iterator<float> x(msg, "x"), rgb(msg, "rgb");
  sensor_msgs::PointCloud2Iterator<uint32_t> count(msg, "count");
  map_.forEach([&](const mapping::MapPoint& p) {
    x[0] = p.xyz.x();
    x[1] = p.xyz.y();
    x[2] = p.xyz.z();
    const uint32_t packed = (uint32_t{p.rgb[0]} << 16) | (uint32_t{p.rgb[1]} << 8) | uint32_t{p.rgb[2]};
    std::memcpy(&*rgb, &packed, sizeof(float));
    *count = p.count;
    ++x, ++rgb, ++count;
  });
  cloud_pub_.publish(msg);
}

void CloudMapper::publishOverlay(const ros::Time& stamp, const Eigen::Isometry3d& map_T_base) {
  const geo::GridGeometry& g = canvas_->grid();
  const Eigen::Vector2d uv = g.mapToPixel(map_T_base.translation().head<2>());
  const int side = static_cast<int>(params_.overlay_window_m / g.resolution);
  const cv::Rect window(static_cast<int>(uv.x()) - side / 2, static_cast<int>(uv.y()) - side / 2, side, side);
  const mapping::OverlayImage image = canvas_->render(satelliteOrBlack(), window);
  if (image.bgr.empty()) return;
  std_msgs::Header header;
  header.stamp = stamp;
  header.frame_id = params_.map_frame;
  overlay_pub_.publish(cv_bridge::CvImage(header, "bgr8", image.bgr).toImageMsg());
}

void CloudMapper::publishInfo(const ros::Time& stamp, double ms, const mapping::InsertCounts& counts) {
  frame_ms_.push_back(ms);
  if (frame_ms_.size() > 100) frame_ms_.erase(frame_ms_.begin());
  std::vector<double> sorted = frame_ms_;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const auto& s = map_.stats();
  diagnostic_msgs::DiagnosticArray info;
  info.header.stamp = stamp;
  diagnostic_msgs::DiagnosticStatus status;
  status.name = "cloud_mapper";
  status.hardware_id = params_.map_frame;
  status.level = counts.dropped > 0 ? diagnostic_msgs::DiagnosticStatus::WARN : diagnostic_msgs::DiagnosticStatus::OK;
  status.message = counts.dropped > 0 ? "map full (max_clusters)" : "ok";
  status.values = {kv("frames", std::to_string(s.frames)), kv("clusters", std::to_string(s.clusters)),
                   kv("cells", std::to_string(s.cells)), kv("invalid_points", std::to_string(s.invalid)),
                   kv("dropped_points", std::to_string(s.dropped)), kv("skipped_clouds", std::to_string(skipped_clouds_)),
                   kv("overlay_px", std::to_string(canvas_ ? canvas_->knownPixels() : 0)),
                   kv("ms", std::to_string(ms)), kv("ms_median", std::to_string(sorted[sorted.size() / 2]))};
  info.status.push_back(status);
  info_pub_.publish(info);
}

bool CloudMapper::save(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& response) {
  std::lock_guard<std::mutex> lock(mutex_);
  namespace fs = std::filesystem;
  try {
    fs::create_directories(params_.save_dir);
    const std::string ply = (fs::path(params_.save_dir) / "cloud.ply").string();
    const size_t bytes = mapping::writePly(ply, map_);
    const std::string grid = (fs::path(params_.save_dir) / "cloud_grid.ply").string();
    const mapping::GridFileStats g = mapping::writeGridPly(grid, map_);
    response.message = ply + " (" + std::to_string(g.clusters) + " points, " + std::to_string(bytes) + " bytes), " + grid +
                       " (" + std::to_string(g.bytes) + " bytes)";
    if (canvas_ && canvas_->knownPixels() > 0) {
      const std::string png = (fs::path(params_.save_dir) / "overlay.png").string();
      mapping::writeOverlay(png, *canvas_, satelliteOrBlack());
      response.message += ", " + png;
    } else {
      response.message += "; no overlay (no " + grid_sub_.getTopic() + " or nothing pasted yet)";
    }
    response.success = true;
  } catch (const std::exception& e) {
    response.success = false;
    response.message = e.what();
    ROS_ERROR("cloud_mapper: ~save: %s", e.what());
  }
  return true;
}

}  // namespace satloc
