#pragma once
/// @file
/// The topview_builder node (also the nodelet satloc/topview_builder): the paper's metric top
/// view of each stereo cloud, accumulated over the last K frames with the VO poses (DESIGN §3, §6).
///
/// Subscribes `stereo/points2` (PointCloud2 with x, y, z and optionally rgb) and tf
/// (base_link <- the cloud's frame for the extrinsics, odom <- base_link for accumulation).
/// Publishes, in base_link at the cloud's stamp and the map's resolution:
/// - `topview/grid` (OccupancyGrid: grey intensity 0-100, -1 unknown),
/// - `topview/features` (OccupancyGrid: 100 feature, 0 none, -1 unknown),
/// - `topview/image` (Image bgr8, 0 = black where unknown).
/// The grid's origin (info.origin) is the base_link (x, y) of its lower-left cell corner:
/// x runs forward along the grid's columns from -behind_m to forward_m, y left along its rows,
/// centred on base_link. The image shows the same cells with row 0 the grid's top row (the
/// largest y, the far left), so forward points right, as the satellite image's east does.
/// An empty cloud, NaNs, a missing tf, a jump in time or in the odometry get a throttled
/// message and no crash.

#include <nav_msgs/OccupancyGrid.h>
#include <dynamic_reconfigure/server.h>
#include <ros/ros.h>
#include <sensor_msgs/PointCloud2.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "satloc/TopviewBuilderConfig.h"
#include "satloc/maps/layers.h"
#include "satloc/ros/input_diagnostics.h"
#include "satloc/topview/top_view.h"

namespace satloc {

/// Parameters of topview_builder, read once at start-up (see config/topview_builder.yaml).
struct TopviewBuilderParams {
  topview::TopViewParams topview;   ///< grid, limits and accumulation
  maps::FeatureParams features;     ///< the shared feature operator (config/features.yaml)
  std::string base_frame = "base_link";
  std::string odom_frame = "odom";
  bool accumulate = true;           ///< false: each view is its own frame alone
  double tf_timeout = 0.2;          ///< s; wait for a transform at the cloud's stamp
  double max_time_jump = 1.0;       ///< s; a larger gap, or a step back in time, restarts the accumulation
  double max_pose_jump_m = 5.0;     ///< m; a larger odom step between two clouds (a VO reset) restarts it
};

class TopviewBuilder {
 public:
  /// Reads the parameters from `pnh` and subscribes/advertises on `nh`.
  /// @throws std::runtime_error (or std::invalid_argument) naming a bad parameter.
  TopviewBuilder(ros::NodeHandle nh, ros::NodeHandle pnh);

 private:
  void readParameters();
  void onCloud(const sensor_msgs::PointCloud2ConstPtr& msg);
  /// Warns once if map_server's resolution differs from ours (the views would not match).
  void onMap(const nav_msgs::OccupancyGridConstPtr& msg);
  /// target <- source at `stamp`, or nothing with `error` naming the frames and tf2's reason.
  std::optional<Eigen::Isometry3d> lookup(const std::string& target, const std::string& source,
                                          const ros::Time& stamp, std::string* error);
  /// Throttled messages for an empty cloud, all-NaN points, nothing usable, or NaNs in a dense cloud.
  void reportDrops(const topview::DropCounts& counts, size_t points, bool dense, const std::string& topic) const;
  /// Restarts the accumulation (with a warning) on a step back in time or a gap over max_time_jump.
  void checkTimeJump(const ros::Time& stamp, const std::string& topic);
  /// Restarts the accumulation (with a warning) when odom jumps by more than max_pose_jump_m.
  void checkPoseJump(const Eigen::Isometry3d& odom_T_base);
  topview::TopView singleFrameView(const topview::FrameCells& cells) const;
  bool anySubscriber() const;
  void publish(const topview::TopView& view, const std_msgs::Header& header);

  ros::NodeHandle nh_, pnh_;
  std::unique_ptr<InputDiagnostics> diagnostics_;  ///< /diagnostics: the clouds' rate, stamps, refusals
  void refuse(const std::string& why);  ///< a throttled error (the cloud is skipped) and the count
  TopviewBuilderParams params_;
  tf2_ros::Buffer tf_buffer_;
  tf2_ros::TransformListener tf_listener_;
  std::unique_ptr<topview::TopViewAccumulator> accumulator_;
  std::unique_ptr<dynamic_reconfigure::Server<TopviewBuilderConfig>> reconfigure_;
  /// dynamic_reconfigure: the point filters at the next cloud; new frames or decay start the
  /// accumulation over; a bad set is refused.
  void onReconfigure(TopviewBuilderConfig& config, uint32_t level);
  ros::Time last_stamp_;
  std::optional<Eigen::Isometry3d> last_pose_;  ///< odom_T_base of the last accumulated cloud
  std::mutex mutex_;  // a nodelet manager may call onCloud from several threads
  ros::Subscriber cloud_sub_, map_sub_;
  ros::Publisher grid_pub_, features_pub_, image_pub_;
};

}  // namespace satloc
