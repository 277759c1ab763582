#pragma once
/// @file
/// Reads pf_localizer's parameters (config/pf_localizer.yaml) from its private NodeHandle.

#include <ros/ros.h>

#include <optional>
#include <string>

#include "satloc/geo/local_frame.h"
#include "satloc/pf/localizer.h"
#include "satloc/pf/lost_monitor.h"
#include "satloc/pf/saved_pose.h"

namespace satloc {

/// Parameters of pf_localizer, read once at start-up (see config/pf_localizer.yaml).
struct PfLocalizerParams {
  std::string map_frame = "map", odom_frame = "odom", base_frame = "base_link";
  std::string init_mode = "known";          ///< known | global
  std::optional<pf::Pose2> init_pose;       ///< ~init_pose [x, y, yaw]; else wait for initialpose
  double init_sigma_xy_m = 5.0, init_sigma_yaw_rad = 0.0873, init_speed_mps = -1.0;
  int particles_known = 2000, particles_global = 50000;
  double transform_tolerance_s = 0.1;
  double max_vo_gap_s = 0.5;                ///< a larger gap between VO messages is reported
  double max_time_jump_back_s = 1.0;        ///< VO this much older than the last restarts the time line
  pf::StepLimits vo_limits;                 ///< ~max_vo_step, ~max_vo_speed, ~max_vo_yaw_rate: unobserved steps
  double features_timeout_s = 1.0;          ///< a frame waits this long (VO time) for its top view
  double stamp_tolerance_s = 0.005;         ///< top view and VO stamps closer than this match
  double distance_max_m = 10.0;             ///< map_server's distance_max_m (I_MDT full scale)
  double road_floor = 1.0e-3;               ///< I_RD below this (rounded to 0 cells) is raised to it
  double gps_sigma_m = 5.0;                 ///< used when a fix has no covariance
  double gps_max_age_s = 0.5;
  double converged_sigma_m = 2.0;           ///< "converged" when the position std dev is below
  int max_published_particles = 2000;
  bool publish_tf = true;                   ///< broadcast map -> odom (off: another node fuses pf/pose)
  int path_max_poses = 10000;               ///< pf/path keeps at most this many poses, older ones thinned (0: all)
  double path_publish_rate_hz = 2.0;        ///< pf/path is republished at most this often (0: every pose)
  double fix_altitude_sigma_m = 10.0;       ///< pf/fix's up std dev: the map is a plane, the road is not
  std::string output_dir;                   ///< where ~save_trajectory writes ("" = not set)
  double save_pose_period_s = 1.0;          ///< save the estimate every this many s of stamps (0 = never)
  bool resume = false;                      ///< start from the last saved pose, if usable
  pf::ResumeParams resume_params;
  pf::LostParams lost;                      ///< when pf/info says lost (kidnapped) and re-converged
  bool lost_relocalize = false;             ///< lost: global localization again (particles_global)
  std::optional<geo::GeoPoint> geo_origin;  ///< from ~geo_origin_lat/lon or ~map's map.yaml
  pf::LocalizerParams core;
};

/// Fills `params` from ~parameters (missing ones keep their defaults).
/// @throws std::runtime_error naming the first parameter that is out of range, or a ~map whose
/// map.yaml cannot be read.
void readPfLocalizerParams(const ros::NodeHandle& pnh, PfLocalizerParams* params);

}  // namespace satloc
