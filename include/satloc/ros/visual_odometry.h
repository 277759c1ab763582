#pragma once
/// @file
/// The visual_odometry node: stereo visual odometry on the rectified pair (DESIGN §3).
/// Publishes `vo/odometry` (nav_msgs/Odometry, odom -> base_link, covariance from the fit),
/// tf `odom -> base_link` and `vo/info` (diagnostic_msgs/DiagnosticArray with matches,
/// inliers, ms and the lost flag); serves `~reset` (std_srvs/Trigger).

#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include <Eigen/Geometry>
#include <diagnostic_msgs/DiagnosticArray.h>
#include <message_filters/subscriber.h>
#include <message_filters/sync_policies/approximate_time.h>
#include <message_filters/sync_policies/exact_time.h>
#include <message_filters/synchronizer.h>
#include <dynamic_reconfigure/server.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <std_srvs/Trigger.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_broadcaster.h>
#include <tf2_ros/transform_listener.h>

#include "satloc/VisualOdometryConfig.h"
#include "satloc/odometry/stereo_odometry.h"
#include "satloc/ros/input_diagnostics.h"

namespace satloc {

/// Parameters of visual_odometry, read once at start-up (see config/visual_odometry.yaml).
struct VisualOdometryParams {
  std::string odom_frame = "odom";        ///< parent frame of the published pose
  std::string base_frame = "base_link";   ///< vehicle frame (child of the pose)
  std::string camera_frame;               ///< left optical frame; empty: the image's frame_id
  bool publish_tf = true;                 ///< broadcast odom -> base_link
  bool approximate_sync = false;          ///< ApproximateTime instead of ExactTime pairing
  int queue_size = 5;                     ///< synchronizer queue (messages)
  double max_stamp_difference = 0.005;    ///< larger left/right stamp gap = unsynced pair (s)
  double max_time_jump = 1.0;             ///< a larger gap, forward or back, resets (s); a smaller step back drops the pair
  bool drop_frozen = true;                ///< drop a pair whose left image repeats the last one byte for byte
  double max_row_disparity = 1.5;         ///< larger median row offset of stereo matches warns (px)
  double tf_timeout = 1.0;                ///< wait for the camera extrinsics per attempt (s)
  odometry::OdometryParams core;          ///< the core pipeline's parameters
};

/// The visual_odometry node class (see the file comment).
class VisualOdometry {
 public:
  /// Reads the parameters and subscribes.
  /// @throws std::runtime_error on an invalid parameter.
  VisualOdometry(ros::NodeHandle nh, ros::NodeHandle pnh);

 private:
  using Image = sensor_msgs::Image;
  using Info = sensor_msgs::CameraInfo;
  using ExactPolicy = message_filters::sync_policies::ExactTime<Image, Image, Info, Info>;
  using ApproxPolicy = message_filters::sync_policies::ApproximateTime<Image, Image, Info, Info>;

  void readParameters();
  /// ~car_* into the core's car check (issue 13). @throws std::runtime_error naming a bad one.
  void readCarLimits(odometry::CarLimits* car);
  void onPair(const sensor_msgs::ImageConstPtr& left, const sensor_msgs::ImageConstPtr& right,
              const sensor_msgs::CameraInfoConstPtr& left_info, const sensor_msgs::CameraInfoConstPtr& right_info);
  /// Why the pair cannot be used, naming the topic ("" if it can); fills `camera`.
  std::string checkInput(const Image& left, const Image& right, const Info& left_info, const Info& right_info,
                         odometry::StereoCamera& camera) const;
  /// base_link -> camera_frame from tf; "" when known, else why not.
  std::string lookupExtrinsics(const std::string& camera_frame);
  void publish(const odometry::FrameResult& result, const ros::Time& stamp, const std::string& camera_frame);
  bool reset(std_srvs::Trigger::Request& request, std_srvs::Trigger::Response& response);

  ros::NodeHandle nh_, pnh_;
  VisualOdometryParams params_;
  std::unique_ptr<InputDiagnostics> diagnostics_;  ///< /diagnostics: the pairs' rate, stamps, refusals
  message_filters::Subscriber<Image> left_sub_, right_sub_;
  message_filters::Subscriber<Info> left_info_sub_, right_info_sub_;
  std::unique_ptr<message_filters::Synchronizer<ExactPolicy>> exact_sync_;
  std::unique_ptr<message_filters::Synchronizer<ApproxPolicy>> approx_sync_;
  ros::Publisher odom_pub_, info_pub_;
  ros::ServiceServer reset_srv_;
  tf2_ros::Buffer tf_buffer_;
  tf2_ros::TransformListener tf_listener_;
  tf2_ros::TransformBroadcaster tf_broadcaster_;

  std::unique_ptr<odometry::StereoOdometry> vo_;
  std::unique_ptr<dynamic_reconfigure::Server<VisualOdometryConfig>> reconfigure_;
  std::mutex reconfigure_mutex_;
  std::optional<odometry::OdometryParams> pending_core_;  ///< reconfigured, for the next pair
  /// dynamic_reconfigure: the new parameters restart the odometry at the next pair.
  void onReconfigure(VisualOdometryConfig& config, uint32_t level);
  bool have_extrinsics_ = false;
  Eigen::Isometry3d base_from_camera_ = Eigen::Isometry3d::Identity();
  /// odom -> base_link of the last published frame, and where a restarted odometry continues
  /// from: odom stays continuous across a reset (REP 105), only ~reset returns to the origin.
  Eigen::Isometry3d last_odom_T_base_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d restart_odom_T_base_ = Eigen::Isometry3d::Identity();
  ros::Time last_stamp_;
  std::size_t last_left_digest_ = 0;  ///< hash of the last left image's bytes: a frozen camera repeats it
  int frames_ = 0;
  int lost_frames_ = 0;
};

}  // namespace satloc
