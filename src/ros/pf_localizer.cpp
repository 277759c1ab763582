#include "satloc/ros/pf_localizer.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <diagnostic_msgs/DiagnosticArray.h>
#include <geometry_msgs/PoseArray.h>
#include <geometry_msgs/TransformStamped.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>

#include "satloc/ros/diagnostics.h"
#include "satloc/ros/pf_inputs.h"
#include "satloc/ros/pf_localizer_params.h"

namespace satloc {
namespace {

constexpr double kPi = 3.14159265358979323846;
const char* const kLayerTopics[3] = {"map/road_likelihood", "map/satellite_features_distance", "map/road"};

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

PfLocalizer::PfLocalizer(ros::NodeHandle nh, ros::NodeHandle pnh) : nh_(nh), pnh_(pnh) {
  readParameters();
  localizer_ = std::make_unique<pf::Localizer>(params_.core);
  lost_monitor_ = pf::LostMonitor(params_.lost);
  if (params_.geo_origin) local_frame_ = std::make_unique<geo::LocalFrame>(*params_.geo_origin);
  particles_pub_ = nh_.advertise<geometry_msgs::PoseArray>("pf/particles", 2);
  pose_pub_ = nh_.advertise<geometry_msgs::PoseWithCovarianceStamped>("pf/pose", 10);
  path_pub_ = nh_.advertise<nav_msgs::Path>("pf/path", 2, true);
  fix_pub_ = nh_.advertise<sensor_msgs::NavSatFix>("pf/fix", 10);
  info_pub_ = nh_.advertise<diagnostic_msgs::DiagnosticArray>("pf/info", 10);
  for (int i = 0; i < 3; ++i) {
    layer_subs_[i] = nh_.subscribe<nav_msgs::OccupancyGrid>(
        kLayerTopics[i], 1, [this, i](const nav_msgs::OccupancyGridConstPtr& msg) { onLayer(msg, i); });
  }
  odom_sub_ = nh_.subscribe("vo/odometry", 50, &PfLocalizer::onOdometry, this);
  features_sub_ = nh_.subscribe("topview/features", 10, &PfLocalizer::onFeatures, this);
  init_sub_ = nh_.subscribe("initialpose", 2, &PfLocalizer::onInitialPose, this);
  gps_sub_ = nh_.subscribe("gps/fix", 10, &PfLocalizer::onGps, this);
  global_srv_ = nh_.advertiseService("global_localization", &PfLocalizer::globalLocalization, this);
  save_srv_ = pnh_.advertiseService("save_trajectory", &PfLocalizer::saveTrajectory, this);
  path_.header.frame_id = params_.map_frame;
  reconfigure_ = std::make_unique<dynamic_reconfigure::Server<PfLocalizerConfig>>(pnh_);
  reconfigure_->setCallback([this](PfLocalizerConfig& config, uint32_t level) { onReconfigure(config, level); });
  if (params_.resume) {
    std::vector<std::string> warnings;
    resume_from_ = loadSavedPose(pnh_, savedPoseFile(params_.output_dir), &warnings);
    for (const auto& w : warnings) ROS_WARN("pf_localizer: ~resume: %s", w.c_str());
    if (!resume_from_) {
      ROS_WARN("pf_localizer: ~resume is on but there is no usable saved pose (parameter %s%s%s); initializing "
               "as init_mode %s says", pnh_.resolveName("saved_pose").c_str(), params_.output_dir.empty() ? "" : ", file ",
               savedPoseFile(params_.output_dir).c_str(), params_.init_mode.c_str());
    }
  }
}

PfLocalizer::~PfLocalizer() {
  if (params_.output_dir.empty() || !localizer_ || !localizer_->initialized()) return;
  const std::string error = save();
  if (!error.empty()) ROS_ERROR("pf_localizer: saving the trajectories on shutdown failed: %s", error.c_str());
}

void PfLocalizer::readParameters() { readPfLocalizerParams(pnh_, &params_); }

void PfLocalizer::onReconfigure(PfLocalizerConfig& c, uint32_t /*level*/) {
  pf::PfParams p = params_.core.pf;
  p.motion.sigma_theta_rad = c.sigma_theta_rad;
  p.motion.sigma_v_mps = c.sigma_v_mps;
  p.motion.vo_gain = c.vo_gain;
  p.motion.vo_gain_v = c.vo_gain_v;
  p.motion.sigma_vo_scale = c.sigma_vo_scale;
  p.weight.vo_weight = c.vo_weight;
  p.weight.s_theta = c.s_theta;
  p.weight.s_d = c.s_d;
  p.weight.road_weight = c.road_weight;
  p.weight.chamfer_weight = c.chamfer_weight;
  p.weight.s_I = c.s_I;
  p.weight.gps_weight = c.gps_weight;
  p.resample.ess_fraction = c.ess_fraction;
  p.resample.kld = c.kld;
  try {
    localizer_->setPfParams(p);
    params_.core.pf = p;
  } catch (const std::exception& e) {
    ROS_ERROR("pf_localizer: reconfiguration refused, the previous values stay: %s", e.what());
  }
}

void PfLocalizer::onLayer(const nav_msgs::OccupancyGridConstPtr& msg, int layer) {
  if (msg->header.frame_id != params_.map_frame) {
    ROS_ERROR("pf_localizer: %s is in frame '%s', not the map frame '%s'; ignored", kLayerTopics[layer],
              msg->header.frame_id.c_str(), params_.map_frame.c_str());
    return;
  }
  layers_[layer] = msg;
  rebuildMap();
}

void PfLocalizer::rebuildMap() {
  if (!layers_[0] || !layers_[1]) return;  // the road mask is optional (global init needs it)
  for (int i = 1; i < 3; ++i) {
    if (layers_[i] && !sameGeometry(layers_[0]->info, layers_[i]->info)) {
      ROS_ERROR("pf_localizer: %s and %s disagree in size, resolution or origin; waiting for a matching pair",
                kLayerTopics[0], kLayerTopics[i]);
      return;
    }
  }
  try {
    auto map = std::make_shared<pf::PfMap>(pfMapFromLayers(*layers_[0], *layers_[1], layers_[2].get(),
                                                          params_.distance_max_m, params_.road_floor));
    localizer_->setMap(map);
    have_map_ = true;
    ROS_INFO("pf_localizer: map %dx%d cells at %.3f m%s", map->grid.width, map->grid.height,
             map->grid.resolution, layers_[2] ? "" : " (no road mask yet: global localization waits for it)");
  } catch (const std::exception& e) {
    ROS_ERROR("pf_localizer: the map layers are unusable: %s", e.what());
  }
}

void PfLocalizer::onOdometry(const nav_msgs::OdometryConstPtr& msg) {
  const auto& p = msg->pose.pose;
  if (!std::isfinite(p.position.x) || !std::isfinite(p.position.y) || !std::isfinite(yawOf(p.orientation))) {
    ROS_ERROR_THROTTLE(5.0, "pf_localizer: vo/odometry at %.3f has a non-finite pose; dropped",
                       msg->header.stamp.toSec());
    return;
  }
  pending_.push_back({msg->header.stamp.toSec(), msg->header.stamp, {p.position.x, p.position.y, yawOf(p.orientation)},
                      msg->twist.covariance[0] < 0.0});
  processQueue();
}

void PfLocalizer::onFeatures(const nav_msgs::OccupancyGridConstPtr& msg) {
  if (msg->data.size() != static_cast<std::size_t>(msg->info.width) * msg->info.height) {
    ROS_ERROR_THROTTLE(5.0, "pf_localizer: topview/features has %zu cells for %ux%u; ignored", msg->data.size(),
                       msg->info.width, msg->info.height);
    return;
  }
  if (msg->header.frame_id != params_.base_frame) {
    ROS_ERROR_THROTTLE(5.0, "pf_localizer: topview/features is in frame '%s', not '%s'; ignored",
                       msg->header.frame_id.c_str(), params_.base_frame.c_str());
    return;
  }
  features_.push_back(msg);
  while (features_.size() > 20) features_.pop_front();
  processQueue();
}

void PfLocalizer::processQueue() {
  const double tol = params_.stamp_tolerance_s;
  while (!pending_.empty()) {
    const Frame frame = pending_.front();
    while (!features_.empty() && features_.front()->header.stamp.toSec() < frame.stamp - tol) features_.pop_front();
    if (!features_.empty() && features_.front()->header.stamp.toSec() <= frame.stamp + tol) {
      const auto features = features_.front();
      features_.pop_front();
      pending_.pop_front();
      processFrame(frame, features);
      continue;
    }
    const bool passed = !features_.empty();  // the next top view is already newer than this frame
    const bool timed_out = pending_.back().stamp - frame.stamp >= params_.features_timeout_s;
    if (!passed && !timed_out) return;
    ROS_WARN_THROTTLE(10.0, "pf_localizer: no topview/features for the VO frame at %.3f; weighed without the "
                      "satellite factor", frame.stamp);
    pending_.pop_front();
    processFrame(frame, nullptr);
  }
}

void PfLocalizer::processFrame(const Frame& frame, const nav_msgs::OccupancyGridConstPtr& features) {
  if (!last_frame_) {
    last_frame_ = frame;
    // Initialized before the first frame (initialpose): the estimate at this frame is the start
    // pose, and publishing it puts map -> odom at the first frame's stamp, where tf users
    // (cloud_mapper) look it up.
    if (localizer_->initialized() || maybeInitialize(frame.stamp)) publish(frame.time);
    return;
  }
  const double dt = frame.stamp - last_frame_->stamp;
  if (dt < -params_.max_time_jump_back_s) {
    restartTimeLine(frame, -dt);
    return;
  }
  if (!(dt > 0.0)) {
    ROS_WARN_THROTTLE(5.0, "pf_localizer: vo/odometry at %.3f is not after the previous message (%.3f); dropped",
                      frame.stamp, last_frame_->stamp);
    return;
  }
  if (dt > params_.max_vo_gap_s) {
    ROS_WARN_THROTTLE(5.0, "pf_localizer: a gap of %.2f s in vo/odometry before %.3f; the particles spread wider",
                      dt, frame.stamp);
  }
  pf::FrameInput in;
  in.stamp = frame.stamp;
  in.step = stepBetween(last_frame_->odom, frame.odom, dt);
  const std::string untrusted = untrustedStep(frame, in.step);
  if (!untrusted.empty()) {
    ROS_WARN_THROTTLE(5.0, "pf_localizer: the VO step into %.3f is unobserved (%s): the particles move by their own "
                      "speeds", frame.stamp, untrusted.c_str());
    in.step = {dt, 0.0, 0.0, false};
  }
  last_frame_ = frame;
  if (!localizer_->initialized()) {
    if (maybeInitialize(frame.stamp)) publish(frame.time);
    return;
  }
  if (!have_map_) {
    ROS_WARN_THROTTLE(10.0, "pf_localizer: no map yet (waiting for latched %s and %s); predicting from VO only",
                      kLayerTopics[0], kLayerTopics[1]);
  }
  addObservations(&in, features);
  try {
    const auto start = std::chrono::steady_clock::now();
    localizer_->update(in);
    last_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  } catch (const std::exception& e) {
    ROS_ERROR_THROTTLE(5.0, "pf_localizer: frame %.3f failed: %s", frame.stamp, e.what());
    return;
  }
  ++frames_;
  const bool relocalize = reportLost(frame.stamp);
  publish(frame.time);
  if (!relocalize) return;
  try {
    localizer_->relocalizeGlobal(frame.stamp, static_cast<std::size_t>(params_.particles_global));
  } catch (const std::exception& e) {
    ROS_ERROR("pf_localizer: global localization after the loss failed: %s", e.what());
  }
}

bool PfLocalizer::reportLost(double stamp) {
  const pf::FrameStats& s = localizer_->filter().stats();
  const double drop_before = lost_monitor_.drop();
  const auto event =
      lost_monitor_.update(stamp, s.log_mean_likelihood, localizer_->cloudSigma(), !localizer_->globalPhase(),
                           s.recovery_particles);
  if (event == pf::LostMonitor::Event::kLost) {
    ROS_WARN("pf_localizer: lost at %.3f: the frame likelihood fell %.1f nats below its average (~lost_drop %.1f)%s",
             stamp, std::max(drop_before, lost_monitor_.drop()), params_.lost.lost_drop,
             params_.lost_relocalize ? "; global localization again"
                                     : "; without ~lost_relocalize (or recovery particles) it stays lost until an "
                                       "initialpose or global_localization");
    return params_.lost_relocalize;
  }
  if (event == pf::LostMonitor::Event::kReconverged) {
    ROS_INFO("pf_localizer: re-converged at %.3f, %.1f s after it was lost", stamp, stamp - lost_monitor_.lostSince());
  }
  return false;
}

std::string PfLocalizer::untrustedStep(const Frame& frame, const pf::OdometryStep& step) const {
  char text[160];
  if (frame.restart) return "visual_odometry restarted";
  if (std::abs(step.dd_obs) > params_.max_vo_speed_mps * step.dt) {
    std::snprintf(text, sizeof text, "a jump of %.1f m in %.2f s, over ~max_vo_speed %.0f m/s", std::abs(step.dd_obs),
                  step.dt, params_.max_vo_speed_mps);
    return text;
  }
  if (std::abs(step.dtheta_obs) > params_.max_vo_yaw_rate * step.dt) {
    std::snprintf(text, sizeof text, "a turn of %.2f rad in %.2f s, over ~max_vo_yaw_rate %.1f rad/s",
                  std::abs(step.dtheta_obs), step.dt, params_.max_vo_yaw_rate);
    return text;
  }
  return "";
}

void PfLocalizer::addObservations(pf::FrameInput* in, const nav_msgs::OccupancyGridConstPtr& features) {
  if (features) {
    in->top_view = featurePoints(*features);
    if (in->top_view.empty()) {
      ROS_WARN_THROTTLE(5.0, "pf_localizer: topview/features at %.3f has no feature cells (value 100); weighed "
                        "without the satellite factor", in->stamp);
    }
  }
  if (gps_ && std::abs(gps_->first - in->stamp) <= params_.gps_max_age_s) in->gps = gps_->second;
  gps_.reset();
}

bool PfLocalizer::maybeInitialize(double stamp) {
  if (resume_from_ && !global_requested_ && resumeFromSaved(stamp)) return true;
  try {
    if (params_.init_mode == "global" || global_requested_) {
      if (!have_map_ || !layers_[2]) {
        ROS_WARN_THROTTLE(10.0, "pf_localizer: global localization waits for the map (%s, %s and map/road)",
                          kLayerTopics[0], kLayerTopics[1]);
        return false;
      }
      localizer_->initGlobal(stamp, params_.init_speed_mps, static_cast<std::size_t>(params_.particles_global));
      global_requested_ = false;
      ROS_INFO("pf_localizer: global localization with %d particles", params_.particles_global);
    } else if (params_.init_pose) {
      const double sxy = params_.init_sigma_xy_m, syaw = params_.init_sigma_yaw_rad;
      localizer_->initKnown(stamp, *params_.init_pose, Eigen::Vector3d(sxy * sxy, sxy * sxy, syaw * syaw).asDiagonal(),
                            params_.init_speed_mps, static_cast<std::size_t>(params_.particles_known));
      params_.init_pose.reset();  // used once; later (re)initializations come from initialpose
    } else {
      ROS_WARN_THROTTLE(10.0, "pf_localizer: waiting for initialpose (init_mode known, no ~init_pose)");
      return false;
    }
  } catch (const std::exception& e) {
    ROS_ERROR_THROTTLE(5.0, "pf_localizer: initialization failed: %s", e.what());
    return false;
  }
  lost_monitor_.reset();
  path_.poses.clear();
  return true;
}

bool PfLocalizer::resumeFromSaved(double stamp) {
  const LoadedPose saved = *resume_from_;
  resume_from_.reset();  // once: later (re)initializations come from initialpose or global_localization
  try {
    const std::optional<pf::Pose2> odom = last_frame_ ? std::optional<pf::Pose2>(last_frame_->odom) : std::nullopt;
    const pf::ResumeStart r = pf::resumeStart(saved.pose, stamp, odom, params_.resume_params);
    localizer_->initKnown(stamp, r.mean, r.cov, r.speed_mps, static_cast<std::size_t>(params_.particles_known));
    ROS_INFO("pf_localizer: resumed from the pose saved at %.3f (%.1f s old, from %s): [%.2f, %.2f, %.3f rad], "
             "carried %.1f m %s to [%.2f, %.2f, %.3f rad], position sigma %.2f m, %d particles",
             saved.pose.stamp, r.age_s, saved.source.c_str(), saved.pose.pose.x, saved.pose.pose.y,
             saved.pose.pose.theta, r.moved_m, r.by_odom ? "by VO" : "dead-reckoned", r.mean.x, r.mean.y,
             r.mean.theta, std::sqrt(std::max(r.cov(0, 0), r.cov(1, 1))), params_.particles_known);
  } catch (const std::exception& e) {
    ROS_WARN("pf_localizer: ~resume: the saved pose from %s is not used: %s; initializing as init_mode %s says",
             saved.source.c_str(), e.what(), params_.init_mode.c_str());
    return false;
  }
  params_.init_pose.reset();
  path_.poses.clear();
  lost_monitor_.reset();
  return true;
}

void PfLocalizer::maybeSavePose(double stamp) {
  if (!(params_.save_pose_period_s > 0.0) || !localizer_->initialized() || localizer_->globalPhase()) return;
  if (last_save_stamp_ >= 0.0 && stamp - last_save_stamp_ < params_.save_pose_period_s &&
      stamp >= last_save_stamp_) {
    return;
  }
  pf::SavedPose saved = pf::snapshot(*localizer_);
  saved.stamp = stamp;
  if (last_frame_) saved.odom = last_frame_->odom;
  try {
    pf::validate(saved);
  } catch (const std::exception& e) {
    ROS_WARN_THROTTLE(10.0, "pf_localizer: the estimate at %.3f is not saved: %s", stamp, e.what());
    return;
  }
  last_save_stamp_ = stamp;
  const std::string error = storeSavedPose(pnh_, params_.output_dir, saved);
  if (!error.empty()) ROS_WARN_THROTTLE(30.0, "pf_localizer: cannot save the pose: %s", error.c_str());
}

void PfLocalizer::onInitialPose(const geometry_msgs::PoseWithCovarianceStampedConstPtr& msg) {
  if (msg->header.frame_id != params_.map_frame) {
    ROS_ERROR("pf_localizer: initialpose is in frame '%s', not '%s'; ignored", msg->header.frame_id.c_str(),
              params_.map_frame.c_str());
    return;
  }
  const auto& p = msg->pose.pose;
  const auto& c = msg->pose.covariance;
  Eigen::Matrix3d cov;
  cov << c[0], c[1], c[5], c[6], c[7], c[11], c[30], c[31], c[35];
  if (cov.llt().info() != Eigen::Success || !cov.allFinite()) {
    const double sxy = params_.init_sigma_xy_m, syaw = params_.init_sigma_yaw_rad;
    ROS_WARN("pf_localizer: initialpose covariance is not positive definite; using ~init_sigma_xy %.2f m and "
             "~init_sigma_yaw %.3f rad", sxy, syaw);
    cov = Eigen::Vector3d(sxy * sxy, sxy * sxy, syaw * syaw).asDiagonal();
  }
  const ros::Time time = last_frame_ ? last_frame_->time : msg->header.stamp;
  const double stamp = time.toSec();
  try {
    localizer_->initKnown(stamp, {p.position.x, p.position.y, yawOf(p.orientation)}, cov, params_.init_speed_mps,
                          static_cast<std::size_t>(params_.particles_known));
  } catch (const std::exception& e) {
    ROS_ERROR("pf_localizer: initialpose rejected: %s", e.what());
    return;
  }
  params_.init_pose.reset();
  resume_from_.reset();
  global_requested_ = false;
  lost_monitor_.reset();
  path_.poses.clear();
  ROS_INFO("pf_localizer: initialized at [%.2f, %.2f, %.3f rad] with %d particles", p.position.x, p.position.y,
           yawOf(p.orientation), params_.particles_known);
  publish(time);
}

void PfLocalizer::onGps(const sensor_msgs::NavSatFixConstPtr& msg) {
  if (msg->status.status < sensor_msgs::NavSatStatus::STATUS_FIX) return;
  if (!local_frame_) {
    ROS_WARN_THROTTLE(30.0, "pf_localizer: gps/fix ignored: no geo origin (set ~geo_origin_lat/lon or ~map)");
    return;
  }
  if (!std::isfinite(msg->latitude) || !std::isfinite(msg->longitude)) {
    ROS_WARN_THROTTLE(5.0, "pf_localizer: gps/fix at %.3f is not finite; ignored", msg->header.stamp.toSec());
    return;
  }
  double sigma = params_.gps_sigma_m;
  if (msg->position_covariance_type != sensor_msgs::NavSatFix::COVARIANCE_TYPE_UNKNOWN) {
    sigma = std::sqrt(std::max(msg->position_covariance[0], msg->position_covariance[4]));
  }
  if (!(sigma > 0.0) || !std::isfinite(sigma)) sigma = params_.gps_sigma_m;
  const Eigen::Vector3d xyz = local_frame_->toMap({msg->latitude, msg->longitude, msg->altitude});
  gps_ = std::make_pair(msg->header.stamp.toSec(), Eigen::Vector3d(xyz.x(), xyz.y(), sigma));
}

void PfLocalizer::publish(const ros::Time& t) {
  const double stamp = t.toSec();
  const pf::Pose2 pose = localizer_->online();
  const Eigen::Matrix3d cov = localizer_->onlineCovariance();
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
  if (!path_.poses.empty() && path_.poses.back().header.stamp == t) path_.poses.pop_back();  // re-estimated
  path_.poses.push_back(stamped);
  path_.header.stamp = t;
  path_pub_.publish(path_);
  publishParticles(out.header);
  if (local_frame_) publishFix(out.header, pose, cov);
  if (last_frame_) publishTransform(t, pose);
  publishDiagnostics(stamp);
  maybeSavePose(stamp);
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
  // ENU position covariance (east, north, up) from the estimate's x, y block.
  fix.position_covariance = {cov(0, 0), cov(0, 1), 0.0, cov(1, 0), cov(1, 1), 0.0, 0.0, 0.0, 0.0};
  fix.position_covariance_type = sensor_msgs::NavSatFix::COVARIANCE_TYPE_KNOWN;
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
  status.message = lost_monitor_.lost() ? (params_.lost_relocalize ? "lost (localizing globally again)" : "lost")
                   : off_map              ? "off the map"
                   : converged            ? "converged"
                                          : "not converged";
  if (lost_monitor_.lost()) status.level = diagnostic_msgs::DiagnosticStatus::ERROR;
  status.values = {kv("ess", std::to_string(s.ess)),
                   kv("particles", std::to_string(localizer_->filter().particles().size())),
                   kv("converged", converged ? "true" : "false"),
                   kv("global_phase", localizer_->globalPhase() ? "true" : "false"),
                   kv("position_sigma_m", std::to_string(sigma)),
                   kv("off_map", std::to_string(s.off_map)),
                   kv("resampled", s.resampled ? "true" : "false"),
                   kv("lost", lost_monitor_.lost() ? "true" : "false"),
                   kv("recovery_particles", std::to_string(s.recovery_particles)),
                   kv("log_likelihood", std::to_string(s.log_mean_likelihood)),
                   kv("likelihood_drop", std::to_string(lost_monitor_.drop())),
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
}

bool PfLocalizer::globalLocalization(std_srvs::Empty::Request&, std_srvs::Empty::Response&) {
  global_requested_ = true;
  const ros::Time time = last_frame_ ? last_frame_->time : ros::Time::now();
  if (maybeInitialize(time.toSec())) publish(time);
  else ROS_WARN("pf_localizer: global_localization requested; it starts once the map with its road is in");
  return true;
}

bool PfLocalizer::saveTrajectory(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& response) {
  const std::string error = save();
  response.success = error.empty();
  response.message = error.empty() ? "wrote " + params_.output_dir + "/trajectory_pf_{online,smoothed}.tum" : error;
  return true;
}

void PfLocalizer::restartTimeLine(const Frame& frame, double back_s) {
  std::string kept = "the filter was not initialized";
  if (localizer_->initialized()) {
    char suffix[48];
    std::snprintf(suffix, sizeof suffix, ".before_%.3f", frame.stamp);
    const std::string error = params_.output_dir.empty() ? "" : save(suffix);
    kept = params_.output_dir.empty() ? "no ~output_dir to keep the trajectories in"
           : error.empty()            ? "the trajectories so far are in trajectory_pf_*" + std::string(suffix) + ".tum"
                                      : "keeping the trajectories so far failed: " + error;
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
  path_.poses.clear();
  if (localizer_->initialized()) publish(frame.time);
}

std::string PfLocalizer::save(const std::string& suffix) {
  if (params_.output_dir.empty()) return "parameter ~output_dir is not set";
  if (!localizer_->initialized()) return "the filter is not initialized yet: no trajectory";
  try {
    std::filesystem::create_directories(params_.output_dir);
    localizer_->writeTrajectories(params_.output_dir + "/trajectory_pf_online" + suffix + ".tum",
                                  params_.output_dir + "/trajectory_pf_smoothed" + suffix + ".tum");
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

}  // namespace satloc
