#pragma once
/// @file
/// The cloud_mapper node (DESIGN §3): merges each stereo cloud into the 3D map of the drive
/// and pastes it into the road overlay, at the pose tf gives (map <- the cloud's frame at
/// the cloud's stamp, normally through pf_localizer's map -> odom and VO's odom -> base_link).
///
/// Subscribes `stereo/points2` (PointCloud2 with float32 x, y, z and optionally rgb), and
/// map_server's latched `map/satellite` (its grid places the overlay canvas) and
/// `map/satellite_image` (the colour image the overlay is blended over). The overlay is made
/// from the clouds themselves, not from `topview/image`: the lowest-z rule needs the points'
/// heights, and topview/image is at the satellite's resolution, not the overlay's finer one.
/// Publishes, throttled to `~publish_period`:
/// - `map/cloud` (PointCloud2 in the map frame: x, y, z, rgb, count; every merged cluster),
/// - `map/overlay` (Image bgr8, frame_id the map frame: the overlay in a square of
///   `~overlay_window_m` around the vehicle, north up, for viewing; the georeferenced overlay is
///   what `~save` writes, with its world file),
/// - `cloud_mapper/info` (DiagnosticArray: frames, clusters, cells, skipped points, ms).
/// Service `~save` (std_srvs/Trigger): writes `~save_dir`/cloud.ply and overlay.png (with
/// overlay.pgw and overlay.yaml), atomically.
/// Bad clouds (no x, y, z, an empty frame_id, NaNs, no tf) get a throttled message naming the
/// topic or frames and are skipped; the node keeps running.

#include <diagnostic_msgs/DiagnosticArray.h>
#include <nav_msgs/OccupancyGrid.h>
#include <ros/ros.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/PointCloud2.h>
#include <std_srvs/Trigger.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "satloc/mapping/cloud_map.h"
#include "satloc/mapping/overlay.h"
#include "satloc/mapping/thinning.h"
#include "satloc/ros/input_diagnostics.h"

namespace satloc {

/// Parameters of cloud_mapper, read once at start-up (see config/cloud_mapper.yaml).
struct CloudMapperParams {
  mapping::CloudMapParams map;
  mapping::OverlayParams overlay;
  std::string map_frame = "map";
  std::string base_frame = "base_link";
  double tf_timeout = 0.1;         ///< s; wait for map <- the cloud's frame at its stamp
  double publish_period = 2.0;     ///< s; map/cloud and map/overlay at most this often
  double overlay_window_m = 100.0; ///< side of the published overlay window around the vehicle (m)
  std::string save_dir = "cloud_mapper";  ///< ~save writes here (relative: to the node's working directory)
};

class CloudMapper {
 public:
  /// Reads the parameters from `pnh` and subscribes/advertises on `nh`.
  /// @throws std::runtime_error naming a bad parameter.
  CloudMapper(ros::NodeHandle nh, ros::NodeHandle pnh);

 private:
  void readParameters();
  void onCloud(const sensor_msgs::PointCloud2ConstPtr& msg);
  void onSatelliteGrid(const nav_msgs::OccupancyGridConstPtr& msg);
  void onSatelliteImage(const sensor_msgs::ImageConstPtr& msg);
  bool save(std_srvs::Trigger::Request& request, std_srvs::Trigger::Response& response);
  /// The satellite image, or black where it has not come (or does not fit the grid).
  cv::Mat satelliteOrBlack();
  std::optional<Eigen::Isometry3d> lookup(const std::string& source, const ros::Time& stamp, std::string* error);
  void publishThrottled(const ros::Time& stamp, const Eigen::Isometry3d& map_T_base);
  void publishCloud(const ros::Time& stamp);
  void publishOverlay(const ros::Time& stamp, const Eigen::Isometry3d& map_T_base);
  void publishInfo(const ros::Time& stamp, double ms, const mapping::InsertCounts& counts);

  ros::NodeHandle nh_, pnh_;
  std::unique_ptr<InputDiagnostics> diagnostics_;  ///< /diagnostics: the clouds' rate, stamps, refusals
  void refuse(const std::string& why);  ///< a throttled error (the cloud is skipped) and the counts
  CloudMapperParams params_;
  tf2_ros::Buffer tf_buffer_;
  tf2_ros::TransformListener tf_listener_;
  std::mutex mutex_;
  mapping::CloudMap map_;
  mapping::ThinnedCloud thin_;  // each cloud thinned, its buffers kept from frame to frame
  std::unique_ptr<mapping::OverlayCanvas> canvas_;  ///< made when map/satellite arrives
  cv::Mat satellite_bgr_;                           ///< from map/satellite_image
  geo::GridGeometry satellite_grid_;                ///< from map/satellite
  ros::Time last_publish_;
  std::vector<double> frame_ms_;                    ///< merge + overlay time of the recent clouds
  size_t skipped_clouds_ = 0;
  ros::Subscriber cloud_sub_, grid_sub_, image_sub_;
  ros::Publisher cloud_pub_, overlay_pub_, info_pub_;
  ros::ServiceServer save_srv_;
};

}  // namespace satloc
