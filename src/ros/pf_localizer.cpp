#include "satloc/ros/pf_localizer.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <diagnostic_msgs/DiagnosticArray.h>
#include <geometry_msgs/PoseArray.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "satloc/ros/diagnostics.h"
#include "satloc/ros/pf_inputs.h"
#include "satloc/ros/pf_localizer_params.h"

namespace satloc {
namespace {

const char* const kLayerTopics[3] = {"map/road_likelihood", "map/satellite_features_distance", "map/road"};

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
  // The standard aggregator topic too (rqt_robot_monitor, diagnostic_aggregator), at most once a
  // second of stamps and at every change of level.
  diagnostics_pub_ = nh_.advertise<diagnostic_msgs::DiagnosticArray>("/diagnostics", 10);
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
  path_poses_ = pf::BoundedPath<geometry_msgs::PoseStamped>(static_cast<std::size_t>(params_.path_max_poses));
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
    startWaitingGlobal();
  } catch (const std::exception& e) {
    ROS_ERROR("pf_localizer: the map layers are unusable: %s", e.what());
  }
}

void PfLocalizer::startWaitingGlobal() {
  // A global start that waited for the map (its first frames came before a large map was
  // built) starts at the frame it waited on, and that frame gets its pose: a lockstep player
  // waits for it, and nothing of the drive is lost.
  const bool global = params_.init_mode == "global" || global_requested_;
  if (!global || !layers_[2] || !last_frame_ || localizer_->initialized()) return;
  if (maybeInitialize(last_frame_->stamp)) publish(last_frame_->time);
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
  const std::string untrusted = pf::untrustedStep(in.step, frame.restart, params_.vo_limits);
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
    const bool scale_before = localizer_->voScaleStarted(), reacquiring_before = localizer_->reacquiring();
    localizer_->update(in);
    if (!scale_before && localizer_->voScaleStarted()) {
      ROS_INFO("pf_localizer: the VO scale model starts at %.3f (the cloud has converged)", frame.stamp);
    }
    if (reacquiring_before != localizer_->reacquiring()) {
      ROS_INFO("pf_localizer: %s at %.3f", reacquiring_before ? "reacquired (the cloud has converged again; the tracking "
                                                              "speed model is back)"
                                                            : "reacquiring after the step VO did not see (a speed memory, "
                                                              "~reacquire_vo_gain_v, until the cloud converges again)",
               frame.stamp);
    }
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
  // The estimate is not to be trusted while lost or still localizing globally: both are "lost"
  // in integrity.csv.
  localizer_->setFit(lost_monitor_.lost() || localizer_->globalPhase(), lost_monitor_.drop());
  reportFit(stamp);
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

void PfLocalizer::reportFit(double stamp) {
  if (!localizer_->fitContradicted()) {
    contradicted_since_ = -1.0;
    return;
  }
  const bool recovered = localizer_->fitRecoveries() > recoveries_reported_;
  recoveries_reported_ = localizer_->fitRecoveries();
  const bool first = contradicted_since_ < 0.0;
  if (first) contradicted_since_ = stamp;
  if (!first && !recovered) return;  // said once; pf/info says it every frame
  ROS_WARN("pf_localizer: contradicted at %.3f: the observations fit the pose %.1f m east, %.1f m north of the "
           "estimate better by over %.0f nats (~fit_contradiction_nats)%s",
           stamp, localizer_->fitOffset().x(), localizer_->fitOffset().y(), params_.core.fit.contradiction_nats,
           recovered ? "; moved ~fit_recover_share of the particles there" : "");
}

bool PfLocalizer::lost() const { return lost_monitor_.lost() || localizer_->fitContradicted(); }

double PfLocalizer::lostSince() const {
  if (lost_monitor_.lost() && contradicted_since_ >= 0.0) return std::min(lost_monitor_.lostSince(), contradicted_since_);
  return lost_monitor_.lost() ? lost_monitor_.lostSince() : contradicted_since_;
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
      const std::string kept = localizer_->initialized() ? "; " + keepTrajectories(stamp) : "";
      localizer_->initGlobal(stamp, params_.init_speed_mps, static_cast<std::size_t>(params_.particles_global));
      global_requested_ = false;
      ROS_INFO("pf_localizer: global localization with %d particles%s", params_.particles_global, kept.c_str());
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
  clearPath();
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
  clearPath();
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
  // A latched initialpose reaches a respawned node again: older than the pose that the node's
  // earlier process saved under this master, it is stale (the fault suite's kill -9 had the
  // node start over at the start of the drive, 100 m behind). A file left by another run does
  // not count: a new run's initialpose is older than that run's last pose too.
  if (resume_from_ && resume_from_->this_session && msg->header.stamp.toSec() < resume_from_->pose.stamp) {
    ROS_INFO("pf_localizer: initialpose stamped %.3f is older than the saved pose (%.3f, from %s): ignored, resuming "
             "from the saved pose", msg->header.stamp.toSec(), resume_from_->pose.stamp, resume_from_->source.c_str());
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
  // A new initialpose mid-run (rviz's 2D Pose Estimate, a bag loop) starts the paths over: keep them.
  const std::string kept = localizer_->initialized() ? "; " + keepTrajectories(stamp) : "";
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
  clearPath();
  ROS_INFO("pf_localizer: initialized at [%.2f, %.2f, %.3f rad] with %d particles%s", p.position.x, p.position.y,
           yawOf(p.orientation), params_.particles_known, kept.c_str());
  // An unstamped initialpose before the first frame: the first frame publishes the start pose
  // (a pose stamped 0 means "no time" to tf and to fusing nodes).
  if (!time.isZero()) publish(time);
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

}  // namespace satloc
