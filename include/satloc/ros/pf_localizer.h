#pragma once
/// @file
/// The pf_localizer node (DESIGN §3): wraps pf::Localizer. Each vo/odometry message is one
/// frame (its distance and yaw change since the previous message are the VO observation),
/// weighed with the top-view features of the same stamp and an optional GPS fix against the
/// map layers of map_server. Publishes pf/particles, pf/pose, pf/path, pf/fix, pf/info and
/// tf map -> odom (future-dated, as amcl); serves global_localization and ~save_trajectory.

#include <deque>
#include <memory>
#include <optional>
#include <string>

#include <Eigen/Core>
#include <diagnostic_msgs/DiagnosticArray.h>
#include <geometry_msgs/PoseStamped.h>
#include <geometry_msgs/PoseWithCovarianceStamped.h>
#include <nav_msgs/OccupancyGrid.h>
#include <nav_msgs/Odometry.h>
#include <nav_msgs/Path.h>
#include <ros/ros.h>
#include <sensor_msgs/NavSatFix.h>
#include <std_msgs/Header.h>
#include <std_srvs/Empty.h>
#include <std_srvs/Trigger.h>
#include <dynamic_reconfigure/server.h>
#include <tf2_ros/transform_broadcaster.h>

#include "satloc/geo/local_frame.h"
#include "satloc/PfLocalizerConfig.h"
#include "satloc/pf/bounded_path.h"
#include "satloc/ros/pf_localizer_params.h"
#include "satloc/ros/pf_resume.h"
#include "satloc/pf/localizer.h"
#include "satloc/pf/lost_monitor.h"

namespace satloc {

/// The pf_localizer node class (see the file comment).
class PfLocalizer {
 public:
  /// @throws std::runtime_error on an invalid parameter.
  PfLocalizer(ros::NodeHandle nh, ros::NodeHandle pnh);
  /// Writes the trajectories into ~output_dir, if set.
  ~PfLocalizer();

 private:
  struct Frame {
    double stamp;
    ros::Time time;  ///< the same stamp, exact: what pf/pose and the tf carry
    pf::Pose2 odom;  ///< odom -> base_link, planar
    bool restart = false;  ///< visual_odometry restarted here (twist covariance -1): no step into it
  };
  void readParameters();
  /// dynamic_reconfigure: applies the new noise and weights, or keeps the old ones if invalid.
  void onReconfigure(PfLocalizerConfig& config, uint32_t level);
  void onLayer(const nav_msgs::OccupancyGridConstPtr& msg, int layer);
  void rebuildMap();
  void onOdometry(const nav_msgs::OdometryConstPtr& msg);
  void onFeatures(const nav_msgs::OccupancyGridConstPtr& msg);
  void onInitialPose(const geometry_msgs::PoseWithCovarianceStampedConstPtr& msg);
  void onGps(const sensor_msgs::NavSatFixConstPtr& msg);
  void processQueue();
  void processFrame(const Frame& frame, const nav_msgs::OccupancyGridConstPtr& features);
  /// Adds the frame's top-view points and a GPS fix close enough in time.
  void addObservations(pf::FrameInput* in, const nav_msgs::OccupancyGridConstPtr& features);
  bool maybeInitialize(double stamp);
  /// Once the map with its road is in: a global start that waited for it, at the last frame.
  void startWaitingGlobal();
  /// Initializes around the saved pose loaded at start-up (~resume), if it is usable at `stamp`.
  bool resumeFromSaved(double stamp);
  /// Saves the estimate (pf_resume.h) when ~save_pose_period_s has passed since the last save.
  void maybeSavePose(double stamp);
  /// Updates lost_monitor_ after a frame and logs when the filter is lost or re-converged.
  /// Returns true when the filter should localize globally again (~lost_relocalize).
  bool reportLost(double stamp);
  void publish(const ros::Time& t);
  void publishParticles(const std_msgs::Header& header);
  void publishPath(const ros::Time& t);  ///< pf/path, at most ~path_publish_rate a second
  void clearPath();  ///< a new start (initialpose, global localization, a jump back in time)
  void publishFix(const std_msgs::Header& header, const pf::Pose2& pose, const Eigen::Matrix3d& cov);
  void publishTransform(const ros::Time& t, const pf::Pose2& pose);
  void publishDiagnostics(double stamp);
  /// pf/info's status on /diagnostics: at most once a second of stamps, and at every change of level.
  void publishAggregated(diagnostic_msgs::DiagnosticArray array);
  /// The integrity (protection radii, lost) of the estimate last published.
  /// Logs a contradicting fit (pf::Localizer::fitContradicted) and keeps since when.
  void reportFit(double stamp);
  pf::Integrity integrity() const;
  /// Lost: by the fall of the likelihood (lost_monitor_) or by a contradicting fit
  /// (pf::Localizer::fitContradicted); since when (valid while lost).
  bool lost() const;
  double lostSince() const;
  bool globalLocalization(std_srvs::Empty::Request& request, std_srvs::Empty::Response& response);
  bool saveTrajectory(std_srvs::Trigger::Request& request, std_srvs::Trigger::Response& response);
  /// Writes trajectory_pf_{online,smoothed}<suffix>.tum into ~output_dir; "" or the error.
  std::string save(const std::string& suffix = "");
  /// A jump back in time (a bag loop, a clock set back): the trajectories so far are kept
  /// (save with a suffix) and the filter starts a new time line around its last estimate.
  void restartTimeLine(const Frame& frame, double back_s);
  /// Before a re-initialization: the trajectories so far to trajectory_pf_*.before_<stamp>.tum;
  /// returns what became of them, for the message.
  std::string keepTrajectories(double stamp);

  ros::NodeHandle nh_, pnh_;
  PfLocalizerParams params_;
  std::unique_ptr<pf::Localizer> localizer_;
  std::unique_ptr<geo::LocalFrame> local_frame_;
  nav_msgs::OccupancyGridConstPtr layers_[3];  ///< road_likelihood, features distance, road
  bool have_map_ = false;
  bool transform_sent_ = false;  ///< map -> odom sent at least once
  ros::Subscriber layer_subs_[3], odom_sub_, features_sub_, init_sub_, gps_sub_;
  ros::Publisher particles_pub_, pose_pub_, path_pub_, fix_pub_, info_pub_, diagnostics_pub_;
  double diagnostics_stamp_ = -1.0;  ///< stamp of the last /diagnostics message
  double path_published_stamp_ = -1.0;  ///< stamp of the last pf/path (< 0: publish the next at once)
  int diagnostics_level_ = -1;       ///< its level
  ros::ServiceServer global_srv_, save_srv_;
  tf2_ros::TransformBroadcaster tf_broadcaster_;
  std::unique_ptr<dynamic_reconfigure::Server<PfLocalizerConfig>> reconfigure_;

  std::deque<Frame> pending_;   ///< VO frames waiting for their top view
  std::deque<nav_msgs::OccupancyGridConstPtr> features_;
  std::optional<Frame> last_frame_;  ///< the previous VO frame (the reference of the next step)
  std::optional<std::pair<double, Eigen::Vector3d>> gps_;  ///< stamp, map x, y, sigma
  bool global_requested_ = false;
  std::optional<LoadedPose> resume_from_;  ///< the saved pose a respawned node starts from (~resume)
  pf::LostMonitor lost_monitor_;           ///< lost (kidnapped) / re-converged, for pf/info and the log
  double contradicted_since_ = -1.0;       ///< stamp from which the fit has contradicted the estimate (< 0: not)
  int recoveries_reported_ = 0;            ///< pf::Localizer::fitRecoveries already logged
  double last_save_stamp_ = -1.0;          ///< stamp of the last saved pose (< 0: none yet)
  nav_msgs::Path path_;  ///< pf/path's header and its last published poses
  pf::BoundedPath<geometry_msgs::PoseStamped> path_poses_;  ///< the estimates, within ~path_max_poses
  int frames_ = 0;
  double last_ms_ = 0.0;
};

}  // namespace satloc
