// pf_localizer's outputs: pf/pose with its covariance, pf/particles, pf/fix, the tf map -> odom,
// pf/info, and the trajectory files (~save_trajectory, shutdown, a jump back in time).
#include "satloc/ros/pf_localizer.h"

#include <Eigen/Eigenvalues>
#include <diagnostic_msgs/DiagnosticArray.h>
#include <geometry_msgs/PoseArray.h>
#include <geometry_msgs/TransformStamped.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "satloc/ros/diagnostics.h"
#include "satloc/ros/pf_inputs.h"
#include "satloc/ros/pf_localizer_params.h"

namespace satloc {
namespace {

geometry_msgs::Quaternion yawQuaternion(double yaw) {
  geometry_msgs::Quaternion q;
  q.z = std::sin(0.5 * yaw);
  q.w = std::cos(0.5 * yaw);
  return q;
}

geometry_msgs::Pose toPose(const pf::Pose2& p) {
  geometry_msgs::Pose pose;
  pose.position.x = p.x;
  pose.position.y = p.y;
  pose.orientation = yawQuaternion(p.theta);
  return pose;
}

}  // namespace

void PfLocalizer::publish(const ros::Time& t) {
  const double stamp = t.toSec();
  const pf::Pose2 pose = localizer_->online();
  // The covariance users see holds the protection radius: its 95 % circle is radius95.
  const Eigen::Matrix3d cov = pf::protectedCovariance(localizer_->onlineCovariance(), integrity().radius95_m);
  geometry_msgs::PoseWithCovarianceStamped out;
  out.header.stamp = t;
  out.header.frame_id = params_.map_frame;
  out.pose.pose = toPose(pose);
  const int idx[3] = {0, 1, 5};  // x, y, yaw in the 6x6 covariance
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out.pose.covariance[idx[r] * 6 + idx[c]] = cov(r, c);
  }
  pose_pub_.publish(out);
  geometry_msgs::PoseStamped stamped;
  stamped.header = out.header;
  stamped.pose = out.pose.pose;
  if (!path_poses_.poses().empty() && path_poses_.poses().back().header.stamp == t) {
    path_poses_.replaceLast(stamped);  // re-estimated
  } else {
    path_poses_.append(stamped);
  }
  publishPath(t);
  publishParticles(out.header);
  if (local_frame_) publishFix(out.header, pose, cov);
  if (last_frame_ && params_.publish_tf) publishTransform(t, pose);
  publishDiagnostics(stamp);
  maybeSavePose(stamp);
}

pf::Integrity PfLocalizer::integrity() const {
  const std::vector<pf::Integrity>& rows = localizer_->integrityPath();
  return rows.empty() ? pf::Integrity{} : rows.back();
}

void PfLocalizer::publishPath(const ros::Time& t) {
  // At most path_publish_rate a second of stamps; a stamp back in time (a bag loop) publishes at once.
  const double stamp = t.toSec(), period = params_.path_publish_rate_hz > 0.0 ? 1.0 / params_.path_publish_rate_hz : 0.0;
  if (path_published_stamp_ >= 0.0 && stamp >= path_published_stamp_ && stamp - path_published_stamp_ < period) return;
  path_.header.stamp = t;
  path_.poses = path_poses_.poses();
  path_pub_.publish(path_);
  path_published_stamp_ = stamp;
}

void PfLocalizer::clearPath() {
  path_poses_.clear();
  path_published_stamp_ = -1.0;
}

void PfLocalizer::publishParticles(const std_msgs::Header& header) {
  if (particles_pub_.getNumSubscribers() == 0) return;
  geometry_msgs::PoseArray cloud;
  cloud.header = header;
  const pf::Particles& P = localizer_->filter().particles();
  const std::size_t stride = std::max<std::size_t>(1, P.size() / std::max(1, params_.max_published_particles));
  for (std::size_t i = 0; i < P.size(); i += stride) cloud.poses.push_back(toPose(P.pose(i)));
  particles_pub_.publish(cloud);
}

void PfLocalizer::publishFix(const std_msgs::Header& header, const pf::Pose2& pose, const Eigen::Matrix3d& cov) {
  sensor_msgs::NavSatFix fix;
  fix.header = header;
  const geo::GeoPoint g = local_frame_->toGeo(Eigen::Vector3d(pose.x, pose.y, 0.0));
  fix.latitude = g.lat;
  fix.longitude = g.lon;
  fix.altitude = g.alt;
  fix.status.status = sensor_msgs::NavSatStatus::STATUS_FIX;
  // ENU position covariance (east, north, up): east and north from the protected x, y block, up
  // from ~fix_altitude_sigma; approximated, since the protection radius widens the cloud's own.
  const double up_var = params_.fix_altitude_sigma_m * params_.fix_altitude_sigma_m;
  fix.position_covariance = {cov(0, 0), cov(0, 1), 0.0, cov(1, 0), cov(1, 1), 0.0, 0.0, 0.0, up_var};
  fix.position_covariance_type = sensor_msgs::NavSatFix::COVARIANCE_TYPE_APPROXIMATED;
  fix_pub_.publish(fix);
}

void PfLocalizer::publishTransform(const ros::Time& t, const pf::Pose2& pose) {
  // map -> odom = map -> base_link (the estimate) * (odom -> base_link)^-1, future-dated
  // by transform_tolerance as amcl does, so that lookups at "now" succeed.
  const pf::Pose2 map_odom = compose(pose, inverse(last_frame_->odom));
  geometry_msgs::TransformStamped tf;
  tf.header.stamp = t + ros::Duration(params_.transform_tolerance_s);
  tf.header.frame_id = params_.map_frame;
  tf.child_frame_id = params_.odom_frame;
  tf.transform.translation.x = map_odom.x;
  tf.transform.translation.y = map_odom.y;
  tf.transform.rotation = yawQuaternion(map_odom.theta);
  if (!transform_sent_) {
    // The first one also at the frame's own stamp: future-dated only, the earliest map -> odom
    // would lie after the first frame, and a lookup for that frame (cloud_mapper's) could never
    // succeed.
    tf.header.stamp = t;
    tf_broadcaster_.sendTransform(tf);
    transform_sent_ = true;
    tf.header.stamp = t + ros::Duration(params_.transform_tolerance_s);
  }
  tf_broadcaster_.sendTransform(tf);
}

void PfLocalizer::publishDiagnostics(double stamp) {
  const pf::FrameStats& s = localizer_->filter().stats();
  const Eigen::Matrix3d cov = localizer_->onlineCovariance();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eigen(Eigen::Matrix2d(cov.topLeftCorner<2, 2>()));
  const double sigma = std::sqrt(std::max(0.0, eigen.eigenvalues().maxCoeff()));
  const bool converged = sigma < params_.converged_sigma_m;
  const std::size_t count = localizer_->filter().particles().size();
  const bool off_map = have_map_ && count > 0 && 2 * s.off_map > count;
  if (off_map) {
    const pf::Pose2 pose = localizer_->online();
    ROS_WARN_THROTTLE(10.0, "pf_localizer: off the map at [%.1f, %.1f] (%zu of %zu particles outside it): no road or "
                      "satellite factor there, predicting from VO alone", pose.x, pose.y, s.off_map, count);
  }
  diagnostic_msgs::DiagnosticArray array;
  array.header.stamp = ros::Time(stamp);
  diagnostic_msgs::DiagnosticStatus status;
  status.name = "pf_localizer";
  status.level = converged && !off_map ? diagnostic_msgs::DiagnosticStatus::OK : diagnostic_msgs::DiagnosticStatus::WARN;
  status.message = lost_monitor_.lost()          ? (params_.lost_relocalize ? "lost (localizing globally again)" : "lost")
                   : localizer_->fitContradicted() ? "lost (the observations contradict the estimate)"
                   : off_map              ? "off the map"
                   : converged            ? "converged"
                                          : "not converged";
  // Lost: WARN, and ERROR once it has lasted kLostErrorS (the estimate has been unusable too long).
  constexpr double kLostErrorS = 30.0;
  const double lost_s = lost() ? stamp - lostSince() : 0.0;
  if (lost()) {
    status.level = lost_s > kLostErrorS ? diagnostic_msgs::DiagnosticStatus::ERROR : diagnostic_msgs::DiagnosticStatus::WARN;
  }
  status.values = {kv("ess", std::to_string(s.ess)),
                   kv("particles", std::to_string(localizer_->filter().particles().size())),
                   kv("converged", converged ? "true" : "false"),
                   kv("global_phase", localizer_->globalPhase() ? "true" : "false"),
                   kv("position_sigma_m", std::to_string(sigma)),
                   kv("off_map", std::to_string(s.off_map)),
                   kv("resampled", s.resampled ? "true" : "false"),
                   kv("lost", lost() ? "true" : "false"),
                   kv("lost_for_s", std::to_string(lost_s)),
                   kv("radius95_m", std::to_string(integrity().radius95_m)),
                   kv("radius99_m", std::to_string(integrity().radius99_m)),
                   kv("recovery_particles", std::to_string(s.recovery_particles)),
                   kv("log_likelihood", std::to_string(s.log_mean_likelihood)),
                   kv("likelihood_drop", std::to_string(lost_monitor_.drop())),
                   kv("fit_advantage_nats", std::to_string(localizer_->fitCheck().advantage())),
                   kv("fit_offset_m", std::to_string(localizer_->fitCheck().bestOffset().norm())),
                   kv("fit_recoveries", std::to_string(localizer_->fitRecoveries())),
                   kv("likelihood_ratio", std::to_string(s.w_slow > 0.0 ? s.w_fast / s.w_slow : 1.0)),
                   kv("cloud_sigma_m", std::to_string(localizer_->cloudSigma())),
                   kv("map", have_map_ ? "true" : "false"),
                   kv("frames", std::to_string(frames_)),
                   kv("ms", std::to_string(last_ms_)),
                   kv("sigma_theta_rad", std::to_string(params_.core.pf.motion.sigma_theta_rad)),
                   kv("sigma_v_mps", std::to_string(params_.core.pf.motion.sigma_v_mps)),
                   kv("chamfer_weight", std::to_string(params_.core.pf.weight.chamfer_weight)),
                   kv("s_I", std::to_string(params_.core.pf.weight.s_I))};
  array.status.push_back(status);
  info_pub_.publish(array);
  publishAggregated(array);
}

void PfLocalizer::publishAggregated(diagnostic_msgs::DiagnosticArray array) {
  const double stamp = array.header.stamp.toSec();
  const int level = array.status[0].level;
  if (level == diagnostics_level_ && diagnostics_stamp_ >= 0.0 && stamp - diagnostics_stamp_ < 1.0 &&
      stamp >= diagnostics_stamp_) {
    return;
  }
  // Unique among the robot's nodes, without the leading slash, as diagnostic_updater names the
  // other nodes' statuses ("satloc/pf_localizer").
  array.status[0].name = ros::this_node::getName().substr(1);
  array.status[0].hardware_id = "satloc";
  diagnostics_pub_.publish(array);
  diagnostics_stamp_ = stamp;
  diagnostics_level_ = level;
}

void PfLocalizer::restartTimeLine(const Frame& frame, double back_s) {
  const std::string kept = keepTrajectories(frame.stamp);
  if (localizer_->initialized()) {
    try {
      localizer_->initKnown(frame.stamp, localizer_->online(), localizer_->onlineCovariance() +
                            Eigen::Matrix3d(Eigen::Vector3d(1.0, 1.0, 0.01).asDiagonal()),
                            params_.init_speed_mps, static_cast<std::size_t>(params_.particles_known));
    } catch (const std::exception& e) {
      ROS_ERROR("pf_localizer: restarting around the last estimate failed: %s", e.what());
    }
  }
  ROS_WARN("pf_localizer: time jumped back by %.2f s to %.3f (a bag loop or a clock set back): the time line restarts "
           "around the last estimate; %s", back_s, frame.stamp, kept.c_str());
  last_frame_ = frame;
  clearPath();
  if (localizer_->initialized()) publish(frame.time);
}

std::string PfLocalizer::keepTrajectories(double stamp) {
  if (!localizer_->initialized()) return "the filter was not initialized";
  if (params_.output_dir.empty()) return "no ~output_dir to keep the trajectories in";
  char suffix[48];
  std::snprintf(suffix, sizeof suffix, ".before_%.3f", stamp);
  const std::string error = save(suffix);
  return error.empty() ? "the trajectories so far are in trajectory_pf_*" + std::string(suffix) + ".tum"
                       : "keeping the trajectories so far failed: " + error;
}

std::string PfLocalizer::save(const std::string& suffix) {
  if (params_.output_dir.empty()) return "parameter ~output_dir is not set";
  if (!localizer_->initialized()) return "the filter is not initialized yet: no trajectory";
  try {
    std::filesystem::create_directories(params_.output_dir);
    localizer_->writeTrajectories(params_.output_dir + "/trajectory_pf_online" + suffix + ".tum",
                                  params_.output_dir + "/trajectory_pf_smoothed" + suffix + ".tum",
                                  params_.output_dir + "/integrity" + suffix + ".csv");
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

}  // namespace satloc
