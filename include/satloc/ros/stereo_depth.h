#pragma once
/// @file
/// The stereo_depth node (also the nodelet satloc/stereo_depth): MR-SGBM disparity and the
/// coloured point cloud of each rectified stereo pair (DESIGN §3).

#include <message_filters/subscriber.h>
#include <message_filters/sync_policies/approximate_time.h>
#include <message_filters/sync_policies/exact_time.h>
#include <message_filters/synchronizer.h>
#include <dynamic_reconfigure/server.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include <atomic>
#include <memory>
#include <mutex>
#include <string>

#include "satloc/StereoDepthConfig.h"
#include "satloc/ros/input_diagnostics.h"
#include "satloc/stereo/ground_reach.h"
#include "satloc/stereo/mr_sgbm.h"
#include "satloc/stereo/point_cloud.h"

namespace satloc {

/// Parameters of stereo_depth, read once at start-up (see config/stereo_depth.yaml).
struct StereoDepthParams {
  stereo::StereoParams stereo;   ///< MR-SGBM settings
  stereo::CloudLimits cloud;     ///< depth limits of the published points
  bool approximate_sync = false; ///< pair images and camera_infos by nearest stamps
  int queue_size = 5;            ///< per input topic and in the synchronizer
  double input_check_s = 5.0;    ///< period of the check that the inputs arrive (s)
  std::string base_frame = "base_link";  ///< on the ground: tf base_frame -> the left frame gives the mount
};

/// Subscribes `stereo/{left,right}/image_rect` and `stereo/{left,right}/camera_info` (in the
/// node handle's namespace) only while `stereo/disparity` or `stereo/points2` has
/// subscribers; computes the disparity for either and the cloud only for `stereo/points2`.
/// Bad input is reported with a throttled error naming the topic, and the frame is skipped.
class StereoDepth {
 public:
  /// Reads the parameters from `pnh` and advertises the outputs on `nh`.
  /// @throws std::runtime_error (or stereo::StereoError) on a bad parameter.
  StereoDepth(ros::NodeHandle nh, ros::NodeHandle pnh);

 private:
  using Image = sensor_msgs::Image;
  using CameraInfo = sensor_msgs::CameraInfo;
  using ExactPolicy = message_filters::sync_policies::ExactTime<Image, Image, CameraInfo, CameraInfo>;
  using ApproximatePolicy =
      message_filters::sync_policies::ApproximateTime<Image, Image, CameraInfo, CameraInfo>;

  void readParameters();
  /// Subscribes the inputs while an output has subscribers, and unsubscribes them after.
  void connectCallback();
  void process(const sensor_msgs::ImageConstPtr& left, const sensor_msgs::ImageConstPtr& right,
               const sensor_msgs::CameraInfoConstPtr& left_info,
               const sensor_msgs::CameraInfoConstPtr& right_info);
  /// Why the images or camera_infos cannot be used, naming the topic; "" if they can.
  std::string checkInputs(const Image& left, const Image& right, const CameraInfo& left_info,
                          const CameraInfo& right_info, stereo::StereoModel* model) const;
  void refuse(const std::string& why);  ///< a throttled error and the diagnostics' count
  /// Once per calibration (and as soon as tf has the camera's mount): warns, naming the cause,
  /// when the disparity range cannot reach the nearest ground the camera sees.
  void checkGroundReach(const stereo::StereoModel& model, const std::string& frame, int height);
  /// dynamic_reconfigure: a new matcher (and depth range) between two pairs; a bad set is refused.
  void onReconfigure(StereoDepthConfig& config, uint32_t level);
  /// Reports inputs that never arrive or never synchronize (a missing camera_info above all).
  void checkArrivals(const ros::WallTimerEvent& event);
  /// Counts a left image, and says so when images come again after more than ~input_check_s without.
  void noteLeftImage();
  /// Under /use_sim_time, warns when images keep arriving (steady) for ~input_check_s of wall time
  /// while ROS time stands still, and says when it goes on again.
  void checkClock(double wall_s, bool steady);

  ros::NodeHandle nh_, pnh_;
  StereoDepthParams params_;
  std::unique_ptr<InputDiagnostics> diagnostics_;  ///< /diagnostics: the stereo pairs' rate, stamps, refusals
  std::unique_ptr<stereo::MrSgbm> matcher_;
  std::unique_ptr<dynamic_reconfigure::Server<StereoDepthConfig>> reconfigure_;
  tf2_ros::Buffer tf_buffer_;
  tf2_ros::TransformListener tf_listener_{tf_buffer_};
  double ground_checked_fb_ = 0.0;  ///< fx * baseline of the calibration the ground check has seen
  std::mutex process_mutex_;   // MrSgbm is not reentrant; a nodelet manager may be multi-threaded
  std::mutex connect_mutex_;
  bool subscribed_ = false;
  message_filters::Subscriber<Image> left_sub_, right_sub_;
  message_filters::Subscriber<CameraInfo> left_info_sub_, right_info_sub_;
  std::unique_ptr<message_filters::Synchronizer<ExactPolicy>> exact_sync_;
  std::unique_ptr<message_filters::Synchronizer<ApproximatePolicy>> approximate_sync_;
  ros::Publisher disparity_pub_, points_pub_;
  ros::WallTimer arrival_timer_;
  // Messages received per input since the last arrival check, and synchronized sets.
  std::atomic<int> left_count_{0}, right_count_{0}, left_info_count_{0}, right_info_count_{0},
      synced_count_{0};
  std::atomic<double> last_left_wall_{0.0};  // wall s of the last left image; 0: none since subscribing
  std::mutex clock_mutex_;
  ros::Time clock_seen_;           // the ROS time at the last left image ...
  double clock_still_since_ = 0.0;  // ... unchanged since this wall time (s)
  bool clock_warned_ = false;
};

}  // namespace satloc
