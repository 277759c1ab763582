#include "satloc/ros/visual_odometry.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include <boost/bind/bind.hpp>
#include <cv_bridge/cv_bridge.h>
#include <nav_msgs/Odometry.h>
#include <sensor_msgs/image_encodings.h>
#include <tf2_eigen/tf2_eigen.h>

#include "satloc/ros/diagnostics.h"
#include "satloc/ros/image_msg.h"

namespace satloc {
namespace {

namespace enc = sensor_msgs::image_encodings;

// Covariance of a right perturbation (body axes) expressed in the parent's axes, which is
// how nav_msgs/Odometry reads the pose covariance.
odometry::Matrix6d to_parent_axes(const odometry::Matrix6d& body, const Eigen::Matrix3d& R) {
  odometry::Matrix6d A = odometry::Matrix6d::Zero();
  A.topLeftCorner<3, 3>() = R;
  A.bottomRightCorner<3, 3>() = R;
  return A * body * A.transpose();
}

void copy_covariance(const odometry::Matrix6d& c, boost::array<double, 36>& out) {
  for (int r = 0; r < 6; ++r)
    for (int k = 0; k < 6; ++k) out[static_cast<std::size_t>(6 * r + k)] = c(r, k);
}

// The pose is exact at the first frame (odom is defined there), but fusing consumers such as
// robot_localization invert the covariance: a floor on its diagonal keeps it positive definite
// (1e-9 m^2 and rad^2: far below any real uncertainty).
constexpr double kMinPoseVariance = 1e-9;

void floor_diagonal(boost::array<double, 36>& cov) {
  for (std::size_t i = 0; i < 36; i += 7) cov[i] = std::max(cov[i], kMinPoseVariance);
}

}  // namespace

VisualOdometry::VisualOdometry(ros::NodeHandle nh, ros::NodeHandle pnh)
    : nh_(nh), pnh_(pnh), tf_listener_(tf_buffer_) {
  readParameters();
  diagnostics_ = std::make_unique<InputDiagnostics>(nh_, pnh_, "stereo/left/image_rect");
  reconfigure_ = std::make_unique<dynamic_reconfigure::Server<VisualOdometryConfig>>(pnh_);
  reconfigure_->setCallback([this](VisualOdometryConfig& config, uint32_t level) { onReconfigure(config, level); });
  odom_pub_ = nh_.advertise<nav_msgs::Odometry>("vo/odometry", 10);
  info_pub_ = nh_.advertise<diagnostic_msgs::DiagnosticArray>("vo/info", 10);
  reset_srv_ = pnh_.advertiseService("reset", &VisualOdometry::reset, this);
  // 3: localize --lockstep keeps up to 3 frames in the chain; a live camera's older frames
  // beyond that are dropped rather than delayed.
  left_sub_.subscribe(nh_, "stereo/left/image_rect", 3);
  right_sub_.subscribe(nh_, "stereo/right/image_rect", 3);
  left_info_sub_.subscribe(nh_, "stereo/left/camera_info", 3);
  right_info_sub_.subscribe(nh_, "stereo/right/camera_info", 3);
  // boost::bind (not a lambda): message_filters calls it with 9 arguments, of which a bind
  // expression ignores the unused NullType ones.
  const auto callback = boost::bind(&VisualOdometry::onPair, this, boost::placeholders::_1, boost::placeholders::_2,
                                    boost::placeholders::_3, boost::placeholders::_4);
  if (params_.approximate_sync) {
    approx_sync_ = std::make_unique<message_filters::Synchronizer<ApproxPolicy>>(
        ApproxPolicy(static_cast<uint32_t>(params_.queue_size)), left_sub_, right_sub_, left_info_sub_, right_info_sub_);
    approx_sync_->registerCallback(callback);
  } else {
    exact_sync_ = std::make_unique<message_filters::Synchronizer<ExactPolicy>>(
        ExactPolicy(static_cast<uint32_t>(params_.queue_size)), left_sub_, right_sub_, left_info_sub_, right_info_sub_);
    exact_sync_->registerCallback(callback);
  }
  ROS_INFO("visual_odometry: waiting for %s and %s (%s sync)", left_sub_.getTopic().c_str(),
           right_sub_.getTopic().c_str(), params_.approximate_sync ? "approximate" : "exact");
}

void VisualOdometry::readCarLimits(odometry::CarLimits* car) {
  pnh_.param("car_check", car->enabled, car->enabled);
  pnh_.param("car_max_slip", car->max_slip_mps, car->max_slip_mps);
  pnh_.param("car_min_turn_radius", car->min_turn_radius_m, car->min_turn_radius_m);
  pnh_.param("car_yaw_rate_slack", car->yaw_rate_slack_rad_s, car->yaw_rate_slack_rad_s);
  pnh_.param("car_max_yaw_rate", car->max_yaw_rate_rad_s, car->max_yaw_rate_rad_s);
  pnh_.param("car_min_accel", car->min_accel_mps2, car->min_accel_mps2);
  pnh_.param("car_max_accel", car->max_accel_mps2, car->max_accel_mps2);
  pnh_.param("car_noise_sigmas", car->noise_sigmas, car->noise_sigmas);
  pnh_.param("car_step_noise_floor", car->step_noise_floor_m, car->step_noise_floor_m);
  pnh_.param("car_yaw_noise_floor", car->yaw_noise_floor_rad, car->yaw_noise_floor_rad);
  try {
    odometry::validate(*car);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(std::string("~") + e.what());
  }
}

void VisualOdometry::readParameters() {
  VisualOdometryParams& p = params_;
  pnh_.param("odom_frame", p.odom_frame, p.odom_frame);
  pnh_.param("base_frame", p.base_frame, p.base_frame);
  pnh_.param("camera_frame", p.camera_frame, p.camera_frame);
  pnh_.param("publish_tf", p.publish_tf, p.publish_tf);
  pnh_.param("approximate_sync", p.approximate_sync, p.approximate_sync);
  pnh_.param("queue_size", p.queue_size, p.queue_size);
  pnh_.param("max_stamp_difference", p.max_stamp_difference, p.max_stamp_difference);
  pnh_.param("max_time_jump", p.max_time_jump, p.max_time_jump);
  pnh_.param("drop_frozen", p.drop_frozen, p.drop_frozen);
  pnh_.param("max_row_disparity", p.max_row_disparity, p.max_row_disparity);
  pnh_.param("tf_timeout", p.tf_timeout, p.tf_timeout);
  odometry::OdometryParams& c = p.core;
  std::string detector = c.features.detector == odometry::Detector::kFast ? "fast" : "min_eigen";
  pnh_.param("detector", detector, detector);
  if (detector != "fast" && detector != "min_eigen") {
    throw std::runtime_error("~detector must be 'min_eigen' or 'fast', got '" + detector + "'");
  }
  c.features.detector = detector == "fast" ? odometry::Detector::kFast : odometry::Detector::kMinEigen;
  pnh_.param("min_eigen_threshold", c.features.min_eigen_threshold, c.features.min_eigen_threshold);
  pnh_.param("eigen_block_px", c.features.eigen_block_px, c.features.eigen_block_px);
  pnh_.param("fast_threshold", c.features.fast_threshold, c.features.fast_threshold);
  pnh_.param("bucket_size_px", c.features.bucket_size_px, c.features.bucket_size_px);
  pnh_.param("bucket_max_features", c.features.bucket_max_features, c.features.bucket_max_features);
  pnh_.param("border_px", c.features.border_px, c.features.border_px);
  pnh_.param("max_disparity_px", c.matching.max_disparity_px, c.matching.max_disparity_px);
  pnh_.param("min_disparity_px", c.matching.min_disparity_px, c.matching.min_disparity_px);
  pnh_.param("epipolar_tolerance_px", c.matching.epipolar_tolerance_px, c.matching.epipolar_tolerance_px);
  pnh_.param("circle_tolerance_px", c.matching.circle_tolerance_px, c.matching.circle_tolerance_px);
  pnh_.param("search_radius_px", c.matching.search_radius_px, c.matching.search_radius_px);
  pnh_.param("predicted_search_radius_px", c.matching.predicted_search_radius_px,
             c.matching.predicted_search_radius_px);
  pnh_.param("max_descriptor_distance", c.matching.max_descriptor_distance, c.matching.max_descriptor_distance);
  pnh_.param("match_bucket_size_px", c.matching.match_bucket_size_px, c.matching.match_bucket_size_px);
  pnh_.param("match_bucket_max", c.matching.match_bucket_max, c.matching.match_bucket_max);
  pnh_.param("refine_window_px", c.matching.refine_window_px, c.matching.refine_window_px);
  pnh_.param("refine_max_shift_px", c.matching.refine_max_shift_px, c.matching.refine_max_shift_px);
  pnh_.param("ransac_iterations", c.motion.ransac_iterations, c.motion.ransac_iterations);
  pnh_.param("ransac_confidence", c.motion.ransac_confidence, c.motion.ransac_confidence);
  pnh_.param("inlier_threshold_px", c.motion.inlier_threshold_px, c.motion.inlier_threshold_px);
  pnh_.param("min_inliers", c.motion.min_inliers, c.motion.min_inliers);
  pnh_.param("gauss_newton_iterations", c.motion.gauss_newton_iterations, c.motion.gauss_newton_iterations);
  int seed = static_cast<int>(c.motion.seed);
  pnh_.param("seed", seed, seed);
  c.motion.seed = static_cast<std::uint32_t>(seed);
  pnh_.param("kf_jerk_linear", c.kalman.jerk_linear, c.kalman.jerk_linear);
  pnh_.param("kf_jerk_angular", c.kalman.jerk_angular, c.kalman.jerk_angular);
  pnh_.param("use_filtered_motion", c.use_filtered_motion, c.use_filtered_motion);
  pnh_.param("use_prediction", c.use_prediction, c.use_prediction);
  pnh_.param("check_rectification", c.check_rectification, c.check_rectification);
  pnh_.param("max_frames_bridged", c.max_frames_bridged, c.max_frames_bridged);
  pnh_.param("predict_with_acceleration", c.predict_with_acceleration, c.predict_with_acceleration);
  pnh_.param("retry_window_fraction", c.retry_window_fraction, c.retry_window_fraction);
  if (!(c.retry_window_fraction > 0.0)) throw std::runtime_error("~retry_window_fraction must be > 0");
  readCarLimits(&c.car);
  pnh_.param("agreement_chi2", c.agreement_chi2, c.agreement_chi2);
  if (p.odom_frame.empty() || p.base_frame.empty()) throw std::runtime_error("~odom_frame and ~base_frame must not be empty");
  if (p.queue_size < 1) throw std::runtime_error("~queue_size must be >= 1");
  if (p.max_time_jump <= 0.0) throw std::runtime_error("~max_time_jump must be > 0 s");
  if (c.features.bucket_max_features < 1 || c.features.bucket_size_px < 4)
    throw std::runtime_error("~bucket_max_features must be >= 1 and ~bucket_size_px >= 4");
  if (c.motion.min_inliers < 3) throw std::runtime_error("~min_inliers must be >= 3");
}

std::string VisualOdometry::checkInput(const Image& left, const Image& right, const Info& left_info,
                                       const Info& right_info, odometry::StereoCamera& camera) const {
  char text[512];
  const double gap = std::abs((left.header.stamp - right.header.stamp).toSec());
  if (gap > params_.max_stamp_difference) {
    std::snprintf(text, sizeof text, "unsynced pair: %s and %s stamps differ by %.4f s (> ~max_stamp_difference %.4f s)",
                  left_sub_.getTopic().c_str(), right_sub_.getTopic().c_str(), gap, params_.max_stamp_difference);
    return text;
  }
  for (const Image* img : {&left, &right}) {
    const std::string problem = imageProblem(*img, kVisualOdometryEncodings);
    if (!problem.empty()) return (img == &left ? left_sub_ : right_sub_).getTopic() + ": " + problem;
  }
  if (left.width != right.width || left.height != right.height || left.width != left_info.width ||
      left.height != left_info.height) {
    std::snprintf(text, sizeof text, "image sizes %ux%u (left), %ux%u (right) and %ux%u (%s) disagree", left.width,
                  left.height, right.width, right.height, left_info.width, left_info.height,
                  left_info_sub_.getTopic().c_str());
    return text;
  }
  // Rectified projection matrices: P_right[3] = -fx * baseline (the stereo_image_proc convention).
  camera.fx = right_info.P[0];
  camera.fy = right_info.P[5];
  camera.cx = right_info.P[2];
  camera.cy = right_info.P[6];
  camera.baseline = camera.fx > 0.0 ? -right_info.P[3] / camera.fx : 0.0;
  if (!camera.valid()) {
    std::snprintf(text, sizeof text, "%s has no valid rectified P (fx=%.3f fy=%.3f, P[3]=%.3f must be -fx*baseline < 0)",
                  right_info_sub_.getTopic().c_str(), camera.fx, camera.fy, right_info.P[3]);
    return text;
  }
  return "";
}

std::string VisualOdometry::lookupExtrinsics(const std::string& camera_frame) {
  if (have_extrinsics_) return "";
  try {
    const auto tf = tf_buffer_.lookupTransform(params_.base_frame, camera_frame, ros::Time(0),
                                               ros::Duration(params_.tf_timeout));
    base_from_camera_ = tf2::transformToEigen(tf.transform);
    have_extrinsics_ = true;
    return "";
  } catch (const tf2::TransformException& e) {
    return "no tf " + params_.base_frame + " -> " + camera_frame +
           " (the static camera extrinsics, e.g. from config/vehicle.yaml): " + e.what();
  }
}

void VisualOdometry::onReconfigure(VisualOdometryConfig& c, uint32_t /*level*/) {
  std::lock_guard<std::mutex> lock(reconfigure_mutex_);
  odometry::OdometryParams p = pending_core_ ? *pending_core_ : params_.core;
  const odometry::OdometryParams before = p;
  p.features.fast_threshold = c.fast_threshold;
  p.features.bucket_max_features = c.bucket_max_features;
  p.matching.predicted_search_radius_px = c.predicted_search_radius_px;
  p.matching.max_descriptor_distance = c.max_descriptor_distance;
  p.motion.inlier_threshold_px = c.inlier_threshold_px;
  p.motion.min_inliers = c.min_inliers;
  p.car.enabled = c.car_check;
  const bool same = p.features.fast_threshold == before.features.fast_threshold &&
                    p.features.bucket_max_features == before.features.bucket_max_features &&
                    p.matching.predicted_search_radius_px == before.matching.predicted_search_radius_px &&
                    p.matching.max_descriptor_distance == before.matching.max_descriptor_distance &&
                    p.motion.inlier_threshold_px == before.motion.inlier_threshold_px &&
                    p.motion.min_inliers == before.motion.min_inliers && p.car.enabled == before.car.enabled;
  if (same) return;  // the server's first call, with the start values
  pending_core_ = p;
}

void VisualOdometry::onPair(const sensor_msgs::ImageConstPtr& left, const sensor_msgs::ImageConstPtr& right,
                            const sensor_msgs::CameraInfoConstPtr& left_info,
                            const sensor_msgs::CameraInfoConstPtr& right_info) {
  diagnostics_->received(left->header.stamp);
  {
    std::lock_guard<std::mutex> lock(reconfigure_mutex_);
    if (pending_core_) {
      params_.core = *pending_core_;
      pending_core_.reset();
      if (vo_) {
        ROS_INFO("visual_odometry: reconfigured: the odometry restarts at %.3f", left->header.stamp.toSec());
        vo_.reset();
      }
    }
  }
  odometry::StereoCamera camera;
  const std::string camera_frame = params_.camera_frame.empty() ? left->header.frame_id : params_.camera_frame;
  std::string problem = checkInput(*left, *right, *left_info, *right_info, camera);
  if (problem.empty()) problem = lookupExtrinsics(camera_frame);
  if (!problem.empty()) {
    if (diagnostics_->rejected(problem)) ROS_ERROR("visual_odometry: %s", problem.c_str());
    return;
  }
  const ros::Time stamp = left->header.stamp;
  if (vo_ && !last_stamp_.isZero()) {
    const double step = (stamp - last_stamp_).toSec();
    if (step == 0.0) {
      ROS_WARN_THROTTLE(5.0, "visual_odometry: a second pair stamped %.3f (a duplicate): dropped", stamp.toSec());
      diagnostics_->rejected("a duplicate stamp");
      return;
    }
    if (step < 0.0 && -step <= params_.max_time_jump) {
      ROS_WARN_THROTTLE(5.0, "visual_odometry: the pair stamped %.3f is %.3f s older than the last one (out of order): "
                        "dropped", stamp.toSec(), -step);
      diagnostics_->rejected("a pair out of order");
      return;
    }
    if (step < 0.0 || step > params_.max_time_jump) {
      ROS_WARN("visual_odometry: time jumped by %.3f s (limit -0 / +%.3f s): resetting the odometry", step,
               params_.max_time_jump);
      vo_.reset();
    }
  }
  if (vo_) {
    const odometry::StereoCamera& c = vo_->camera();
    if (c.fx != camera.fx || c.fy != camera.fy || c.cx != camera.cx || c.cy != camera.cy || c.baseline != camera.baseline) {
      ROS_WARN("visual_odometry: the camera calibration changed: resetting the odometry");
      vo_.reset();
    }
  }
  // A camera that hangs can repeat its last image under new stamps: VO would see a car at rest.
  const std::size_t digest =
      std::hash<std::string_view>()({reinterpret_cast<const char*>(left->data.data()), left->data.size()});
  if (params_.drop_frozen && vo_ && digest == last_left_digest_) {
    ROS_WARN_THROTTLE(5.0, "visual_odometry: the pair stamped %.3f has the very pixels of the last one (a frozen "
                      "camera?): dropped", stamp.toSec());
    diagnostics_->rejected("the very pixels of the last pair (a frozen camera?)");
    return;
  }
  last_left_digest_ = digest;
  if (!vo_) {
    vo_ = std::make_unique<odometry::StereoOdometry>(camera, params_.core);
    vo_->set_vehicle(base_from_camera_);  // the car check judges each step in base_link
    restart_odom_T_base_ = last_odom_T_base_;  // a restart carries on from where odom was
  }
  odometry::FrameResult result;
  try {
    const cv::Mat l = imageToCv(left, kVisualOdometryEncodings, enc::MONO8);
    const cv::Mat r = imageToCv(right, kVisualOdometryEncodings, enc::MONO8);
    result = vo_->process(l, r, stamp.toSec());
  } catch (const std::exception& e) {
    ROS_ERROR_THROTTLE(5.0, "visual_odometry: frame at %.3f rejected (%s): resetting", stamp.toSec(), e.what());
    diagnostics_->rejected(std::string("the frame failed: ") + e.what());
    vo_.reset();
    return;
  }
  last_stamp_ = stamp;
  if (result.row_disparity_px > params_.max_row_disparity) {
    ROS_WARN_THROTTLE(5.0, "visual_odometry: stereo matches are %.1f px apart in rows (> ~max_row_disparity %.1f px): "
                      "is the pair rectified? Use the image_rect topics of stereo_image_proc",
                      result.row_disparity_px, params_.max_row_disparity);
  }
  ++frames_;
  if (result.rejected) {
    ROS_WARN_THROTTLE(2.0, "visual_odometry: the step at %.3f is not one a car makes (%s): rejected, predicting from the "
                      "Kalman filter", stamp.toSec(), result.car.reason.c_str());
  } else if (result.lost) {
    ROS_WARN_THROTTLE(2.0, "visual_odometry: lost at %.3f (%d matches, %d inliers): predicting from the Kalman filter",
                      stamp.toSec(), result.matches, result.inliers);
  }
  if (result.lost) ++lost_frames_;
  publish(result, stamp, camera_frame);
  diagnostics_->processed();
}

void VisualOdometry::publish(const odometry::FrameResult& result, const ros::Time& stamp,
                             const std::string& camera_frame) {
  // odom is base_link at the first frame: odom_T_base = B * pose * B^-1, B = base_T_camera;
  // after a reset, that composed onto where odom was (restart_odom_T_base_).
  const Eigen::Isometry3d& B = base_from_camera_;
  const Eigen::Isometry3d odom_T_base = restart_odom_T_base_ * B * result.pose * B.inverse();
  last_odom_T_base_ = odom_T_base;
  const odometry::Matrix6d AdB = odometry::adjoint(B);

  nav_msgs::Odometry odom;
  odom.header.stamp = stamp;
  odom.header.frame_id = params_.odom_frame;
  odom.child_frame_id = params_.base_frame;
  odom.pose.pose = tf2::toMsg(odom_T_base);
  copy_covariance(to_parent_axes(AdB * result.pose_covariance * AdB.transpose(), odom_T_base.linear()),
                  odom.pose.covariance);
  floor_diagonal(odom.pose.covariance);
  const odometry::Vector6d twist = AdB * result.velocity;  // camera twist -> base_link twist
  odom.twist.twist.linear.x = twist[0];
  odom.twist.twist.linear.y = twist[1];
  odom.twist.twist.linear.z = twist[2];
  odom.twist.twist.angular.x = twist[3];
  odom.twist.twist.angular.y = twist[4];
  odom.twist.twist.angular.z = twist[5];
  copy_covariance(AdB * result.velocity_covariance * AdB.transpose(), odom.twist.covariance);
  // The first frame after a start or a reset has no motion: its twist is unknown, which the
  // covariance says with -1 on the diagonal (sensor_msgs/Imu's convention for "not available").
  // pf_localizer then predicts the step into it from the particles' own speeds.
  if (result.first) {
    for (int i = 0; i < 6; ++i) odom.twist.covariance[i * 7] = -1.0;
  }
  odom_pub_.publish(odom);

  if (params_.publish_tf) {
    geometry_msgs::TransformStamped tf = tf2::eigenToTransform(odom_T_base);
    tf.header.stamp = stamp;
    tf.header.frame_id = params_.odom_frame;
    tf.child_frame_id = params_.base_frame;
    tf_broadcaster_.sendTransform(tf);
  }

  diagnostic_msgs::DiagnosticArray info;
  info.header.stamp = stamp;
  diagnostic_msgs::DiagnosticStatus status;
  status.name = "visual_odometry";
  status.hardware_id = camera_frame;
  status.level = result.lost ? diagnostic_msgs::DiagnosticStatus::WARN : diagnostic_msgs::DiagnosticStatus::OK;
  status.message = result.first ? "first frame" : result.rejected ? "rejected: " + result.car.reason
                                                 : result.lost   ? "lost"
                                                 : result.widened > 1.0 ? "tracking (widened)" : "tracking";
  status.values = {kv("matches", std::to_string(result.matches)),
                   kv("inliers", std::to_string(result.inliers)),
                   kv("ms", std::to_string(result.ms)),
                   kv("lost", result.lost ? "true" : "false"),
                   kv("wide_retry", result.wide_retry ? "true" : "false"),
                   kv("rejected", result.rejected ? "true" : "false"),
                   kv("widened", std::to_string(result.widened)),
                   kv("agreement_d2", std::to_string(result.agreement_d2)),
                   kv("speed_mps", std::to_string(result.car.speed_mps)),
                   kv("slip_mps", std::to_string(result.car.slip_mps)),
                   kv("features", std::to_string(result.features_left)),
                   kv("circles_closed", std::to_string(result.circles_closed)),
                   kv("rms_px", std::to_string(result.rms_px)),
                   kv("row_disparity_px", std::to_string(result.row_disparity_px)),
                   kv("frames", std::to_string(frames_)),
                   kv("lost_frames", std::to_string(lost_frames_))};
  info.status.push_back(status);
  info_pub_.publish(info);
}

bool VisualOdometry::reset(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& response) {
  vo_.reset();
  last_stamp_ = ros::Time();
  last_odom_T_base_ = Eigen::Isometry3d::Identity();
  frames_ = lost_frames_ = 0;
  response.success = true;
  response.message = "visual_odometry reset: the next pair starts again at the odom origin";
  ROS_INFO("visual_odometry: %s", response.message.c_str());
  return true;
}

}  // namespace satloc
