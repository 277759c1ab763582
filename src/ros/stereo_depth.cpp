#include "satloc/ros/stereo_depth.h"

#include <cv_bridge/cv_bridge.h>
#include <sensor_msgs/image_encodings.h>
#include <sensor_msgs/point_cloud2_iterator.h>
#include <stereo_msgs/DisparityImage.h>
#include <tf2_eigen/tf2_eigen.h>

#include <boost/bind/bind.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include "satloc/ros/image_msg.h"

namespace satloc {
namespace {

namespace enc = sensor_msgs::image_encodings;

std::array<double, 12> projection(const sensor_msgs::CameraInfo& info) {
  std::array<double, 12> p;
  std::copy(info.P.begin(), info.P.end(), p.begin());
  return p;
}

// The image as the core takes it: mono8 as it is, colour as BGR (shared, not copied, if it
// is already bgr8).
cv::Mat toCore(const sensor_msgs::ImageConstPtr& msg) {
  const std::string target = msg->encoding == enc::MONO8 ? enc::MONO8 : enc::BGR8;
  return imageToCv(msg, kStereoDepthEncodings, target);
}

sensor_msgs::PointCloud2 toPointCloud2(const stereo::PointCloud& cloud, const std_msgs::Header& header) {
  sensor_msgs::PointCloud2 msg;
  msg.header = header;
  sensor_msgs::PointCloud2Modifier modifier(msg);
  modifier.setPointCloud2Fields(4, "x", 1, sensor_msgs::PointField::FLOAT32, "y", 1,
                                sensor_msgs::PointField::FLOAT32, "z", 1,
                                sensor_msgs::PointField::FLOAT32, "rgb", 1,
                                sensor_msgs::PointField::FLOAT32);
  modifier.resize(cloud.size());
  msg.height = 1;
  msg.width = static_cast<uint32_t>(cloud.size());
  msg.is_dense = true;  // invalid and NaN points are dropped by the core
  sensor_msgs::PointCloud2Iterator<float> x(msg, "x"), y(msg, "y"), z(msg, "z"), rgb(msg, "rgb");
  for (size_t i = 0; i < cloud.size(); ++i, ++x, ++y, ++z, ++rgb) {
    *x = cloud.xyz[i].x;
    *y = cloud.xyz[i].y;
    *z = cloud.xyz[i].z;
    // PCL's convention: 0x00RRGGBB in the bytes of a float32 field named rgb.
    const uint32_t packed = (uint32_t{cloud.rgb[i][0]} << 16) | (uint32_t{cloud.rgb[i][1]} << 8) |
                            uint32_t{cloud.rgb[i][2]};
    std::memcpy(&*rgb, &packed, sizeof(float));
  }
  return msg;
}

}  // namespace

StereoDepth::StereoDepth(ros::NodeHandle nh, ros::NodeHandle pnh) : nh_(nh), pnh_(pnh) {
  readParameters();
  diagnostics_ = std::make_unique<InputDiagnostics>(nh_, pnh_, "stereo/left/image_rect");
  matcher_ = std::make_unique<stereo::MrSgbm>(params_.stereo);
  const int q = params_.queue_size;
  // The synchronizer calls boost::bind on its callback with 9 arguments, which a lambda
  // cannot take; a bind expression drops the 5 unused ones.
  namespace ph = boost::placeholders;
  const auto callback = boost::bind(&StereoDepth::process, this, ph::_1, ph::_2, ph::_3, ph::_4);
  if (params_.approximate_sync) {
    approximate_sync_ = std::make_unique<message_filters::Synchronizer<ApproximatePolicy>>(
        ApproximatePolicy(q), left_sub_, right_sub_, left_info_sub_, right_info_sub_);
    approximate_sync_->registerCallback(
        callback);
  } else {
    exact_sync_ = std::make_unique<message_filters::Synchronizer<ExactPolicy>>(
        ExactPolicy(q), left_sub_, right_sub_, left_info_sub_, right_info_sub_);
    exact_sync_->registerCallback(
        callback);
  }
  // Arrival counters beside the synchronizer, so that a missing input can be named.
  left_sub_.registerCallback([this](const sensor_msgs::ImageConstPtr&) { noteLeftImage(); });
  right_sub_.registerCallback([this](const sensor_msgs::ImageConstPtr&) { ++right_count_; });
  left_info_sub_.registerCallback([this](const sensor_msgs::CameraInfoConstPtr&) { ++left_info_count_; });
  right_info_sub_.registerCallback([this](const sensor_msgs::CameraInfoConstPtr&) { ++right_info_count_; });

  // Hold the lock while advertising: a subscriber may connect before the publishers are set.
  std::lock_guard<std::mutex> lock(connect_mutex_);
  const auto connect = [this](const ros::SingleSubscriberPublisher&) { connectCallback(); };
  disparity_pub_ = nh_.advertise<stereo_msgs::DisparityImage>("stereo/disparity", 1, connect, connect);
  points_pub_ = nh_.advertise<sensor_msgs::PointCloud2>("stereo/points2", 1, connect, connect);
  arrival_timer_ = nh_.createWallTimer(ros::WallDuration(params_.input_check_s),
                                       &StereoDepth::checkArrivals, this);
  reconfigure_ = std::make_unique<dynamic_reconfigure::Server<StereoDepthConfig>>(pnh_);
  reconfigure_->setCallback([this](StereoDepthConfig& config, uint32_t level) { onReconfigure(config, level); });
  const auto& s = params_.stereo;
  ROS_INFO("stereo_depth: %s, %d level(s), %d disparities (%d at full resolution), rows %.2f-%.2f of the image "
           "(%.2f-%.2f at full resolution), %d thread(s) (0 = OpenCV's), %s sync; waiting for subscribers on %s and %s",
           s.levels > 1 ? "MR-SGBM" : "SGBM", s.levels, s.num_disparities, matcher_->levelDisparities().front(),
           s.roi_top_fraction, s.roi_bottom_fraction, s.roi_top_fraction,
           s.levels > 1 ? s.fine_bottom_fraction : s.roi_bottom_fraction, s.threads,
           params_.approximate_sync ? "approximate" : "exact",
           disparity_pub_.getTopic().c_str(), points_pub_.getTopic().c_str());
}

void StereoDepth::readParameters() {
  stereo::StereoParams& s = params_.stereo;
  pnh_.param("levels", s.levels, s.levels);
  pnh_.param("num_disparities", s.num_disparities, s.num_disparities);
  pnh_.param("fine_disparities", s.fine_disparities, s.fine_disparities);
  pnh_.param("block_size", s.block_size, s.block_size);
  pnh_.param("p1", s.p1, s.p1);
  pnh_.param("p2", s.p2, s.p2);
  std::string mode = "3way";
  pnh_.param("mode", mode, mode);
  s.mode = stereo::sgbmModeFromString(mode);
  pnh_.param("uniqueness_ratio", s.uniqueness_ratio, s.uniqueness_ratio);
  pnh_.param("pre_filter_cap", s.pre_filter_cap, s.pre_filter_cap);
  pnh_.param("lr_max_diff", s.lr_max_diff, s.lr_max_diff);
  pnh_.param("speckle_window", s.speckle_window, s.speckle_window);
  pnh_.param("speckle_range", s.speckle_range, s.speckle_range);
  pnh_.param("fill_left_border", s.fill_left_border, s.fill_left_border);
  pnh_.param("fill_max_excess", s.fill_max_excess, s.fill_max_excess);
  pnh_.param("roi_top_fraction", s.roi_top_fraction, s.roi_top_fraction);
  pnh_.param("roi_bottom_fraction", s.roi_bottom_fraction, s.roi_bottom_fraction);
  pnh_.param("fine_bottom_fraction", s.fine_bottom_fraction, s.fine_bottom_fraction);
  pnh_.param("threads", s.threads, s.threads);
  pnh_.param("search_width", s.search_width, s.search_width);
  pnh_.param("search_margin", s.search_margin, s.search_margin);
  pnh_.param("sgm_paths", s.sgm_paths, s.sgm_paths);
  pnh_.param("fine_sgm_paths", s.fine_sgm_paths, s.fine_sgm_paths);
  s.validate();
  pnh_.param("min_depth", params_.cloud.min_depth, params_.cloud.min_depth);
  pnh_.param("max_depth", params_.cloud.max_depth, params_.cloud.max_depth);
  if (!(params_.cloud.min_depth >= 0.0 && params_.cloud.max_depth > params_.cloud.min_depth))
    throw std::runtime_error("parameters ~min_depth and ~max_depth need 0 <= min_depth < max_depth (m)");
  pnh_.param("approximate_sync", params_.approximate_sync, params_.approximate_sync);
  pnh_.param("queue_size", params_.queue_size, params_.queue_size);
  if (params_.queue_size < 1) throw std::runtime_error("parameter ~queue_size must be >= 1");
  pnh_.param("input_check_s", params_.input_check_s, params_.input_check_s);
  pnh_.param("base_frame", params_.base_frame, params_.base_frame);
  if (!(params_.input_check_s > 0.0)) throw std::runtime_error("parameter ~input_check_s must be > 0 (s)");
}

void StereoDepth::connectCallback() {
  std::lock_guard<std::mutex> lock(connect_mutex_);
  const bool wanted = disparity_pub_.getNumSubscribers() > 0 || points_pub_.getNumSubscribers() > 0;
  if (wanted && !subscribed_) {
    const int q = params_.queue_size;
    left_sub_.subscribe(nh_, "stereo/left/image_rect", q);
    right_sub_.subscribe(nh_, "stereo/right/image_rect", q);
    left_info_sub_.subscribe(nh_, "stereo/left/camera_info", q);
    right_info_sub_.subscribe(nh_, "stereo/right/camera_info", q);
    last_left_wall_ = 0.0;  // a gap while nobody listened is not the camera's
    subscribed_ = true;
  } else if (!wanted && subscribed_) {
    left_sub_.unsubscribe();
    right_sub_.unsubscribe();
    left_info_sub_.unsubscribe();
    right_info_sub_.unsubscribe();
    subscribed_ = false;
  }
}

std::string StereoDepth::checkInputs(const Image& left, const Image& right, const CameraInfo& left_info,
                                     const CameraInfo& right_info, stereo::StereoModel* model) const {
  char text[512];
  for (const Image* image : {&left, &right}) {
    const std::string problem = imageProblem(*image, kStereoDepthEncodings);
    if (!problem.empty()) return (image == &left ? left_sub_ : right_sub_).getTopic() + ": " + problem;
  }
  // Mixed encodings are fine (both are matched in grey); mixed sizes are not.
  if (left.width != right.width || left.height != right.height) {
    std::snprintf(text, sizeof text, "left and right images differ in size (%s: %ux%u %s, %s: %ux%u %s)",
                  left_sub_.getTopic().c_str(), left.width, left.height, left.encoding.c_str(),
                  right_sub_.getTopic().c_str(), right.width, right.height, right.encoding.c_str());
    return text;
  }
  if ((left_info.width != 0 && (left_info.width != left.width || left_info.height != left.height))) {
    std::snprintf(text, sizeof text, "%s is for %ux%u images but %s is %ux%u", left_info_sub_.getTopic().c_str(),
                  left_info.width, left_info.height, left_sub_.getTopic().c_str(), left.width, left.height);
    return text;
  }
  try {
    *model = stereo::StereoModel::fromProjections(projection(left_info), projection(right_info));
  } catch (const stereo::StereoError& e) {
    return std::string(e.what()) + " (" + left_info_sub_.getTopic() + ", " + right_info_sub_.getTopic() + ")";
  }
  return "";
}

void StereoDepth::refuse(const std::string& why) {
  if (diagnostics_->rejected(why)) ROS_ERROR("stereo_depth: %s; skipping the pair", why.c_str());
}

void StereoDepth::process(const sensor_msgs::ImageConstPtr& left, const sensor_msgs::ImageConstPtr& right,
                          const sensor_msgs::CameraInfoConstPtr& left_info,
                          const sensor_msgs::CameraInfoConstPtr& right_info) {
  ++synced_count_;
  const bool want_cloud = points_pub_.getNumSubscribers() > 0;
  if (!want_cloud && disparity_pub_.getNumSubscribers() == 0) return;
  diagnostics_->received(left->header.stamp);
  stereo::StereoModel model;
  const std::string problem = checkInputs(*left, *right, *left_info, *right_info, &model);
  if (!problem.empty()) {
    refuse(problem);
    return;
  }
  checkGroundReach(model, left->header.frame_id, static_cast<int>(left->height));
  try {
    const cv::Mat left_image = toCore(left);
    const cv::Mat right_image = toCore(right);
    cv::Mat disparity;
    cv::Range rows;
    int max_disparity = 0;
    stereo::CloudLimits cloud_params;
    {  // the matcher and the depth range as they are for this pair (onReconfigure may swap them)
      std::lock_guard<std::mutex> lock(process_mutex_);
      disparity = matcher_->compute(left_image, right_image);
      rows = matcher_->roiRows(disparity.rows);
      max_disparity = matcher_->maxDisparity();
      cloud_params = params_.cloud;
    }
    if (disparity_pub_.getNumSubscribers() > 0) {
      auto msg = boost::make_shared<stereo_msgs::DisparityImage>();
      msg->header = left->header;
      msg->image = *cv_bridge::CvImage(left->header, enc::TYPE_32FC1, disparity).toImageMsg();
      msg->f = static_cast<float>(model.fx);
      msg->T = static_cast<float>(model.baseline);
      msg->valid_window.x_offset = 0;
      msg->valid_window.y_offset = static_cast<uint32_t>(rows.start);
      msg->valid_window.width = static_cast<uint32_t>(disparity.cols);
      msg->valid_window.height = static_cast<uint32_t>(rows.size());
      msg->min_disparity = 0.0f;
      msg->max_disparity = static_cast<float>(max_disparity);
      msg->delta_d = 1.0f / 16.0f;  // SGBM's sub-pixel step
      disparity_pub_.publish(msg);
    }
    if (want_cloud) {
      const stereo::PointCloud cloud = stereo::reprojectToCloud(disparity, left_image, model, cloud_params);
      // As a shared pointer: a nodelet in the same manager (topview_builder, cloud_mapper)
      // gets this message itself, without serialization.
      points_pub_.publish(boost::make_shared<sensor_msgs::PointCloud2>(toPointCloud2(cloud, left->header)));
    }
    diagnostics_->processed();
  } catch (const std::exception& e) {  // cv_bridge, OpenCV or the core: skip the pair, keep running
    char text[96];
    std::snprintf(text, sizeof text, "cannot process the pair at %.3f s from ", left->header.stamp.toSec());
    refuse(text + left_sub_.getTopic() + ": " + e.what());
  }
}

void StereoDepth::checkGroundReach(const stereo::StereoModel& model, const std::string& frame, int height) {
  const double fb = model.fx * model.baseline;
  if (fb == ground_checked_fb_ || frame.empty()) return;
  geometry_msgs::TransformStamped mount_tf;
  try {
    mount_tf = tf_buffer_.lookupTransform(params_.base_frame, frame, ros::Time(0));
  } catch (const tf2::TransformException&) {
    return;  // no mount yet: the next pair tries again
  }
  ground_checked_fb_ = fb;
  const Eigen::Isometry3d base_T_camera = tf2::transformToEigen(mount_tf);
  const Eigen::Vector3d axis = base_T_camera.linear() * Eigen::Vector3d::UnitZ();  // the optical axis
  const stereo::CameraMount mount{base_T_camera.translation().z(), std::asin(std::clamp(-axis.z(), -1.0, 1.0))};
  if (!(mount.height_m > 0.0)) return;
  cv::Range rows;
  int max_disparity = 0;
  {
    std::lock_guard<std::mutex> lock(process_mutex_);
    rows = matcher_->roiRows(height);
    max_disparity = matcher_->maxDisparity();
  }
  const stereo::GroundReach reach = stereo::groundReach(model, mount, rows.end - 1, max_disparity);
  if (reach.reaches()) return;
  ROS_WARN("stereo_depth: with fx * baseline = %.0f px m, disparities up to %d px reach down to %.2f m, but the "
           "camera (%.2f m above %s, %.1f deg down) sees the ground from %.2f m at row %d: the road nearer than %.2f m "
           "gets no depth; set ~num_disparities to %d or more", fb, max_disparity, reach.nearest_matched_m,
           mount.height_m, params_.base_frame.c_str(), mount.pitch_down_rad * 180.0 / M_PI, reach.nearest_ground_m,
           rows.end - 1, reach.nearest_matched_m, reach.disparities_needed);
}

void StereoDepth::onReconfigure(StereoDepthConfig& c, uint32_t /*level*/) {
  StereoDepthParams p = params_;
  p.stereo.uniqueness_ratio = c.uniqueness_ratio;
  p.stereo.lr_max_diff = c.lr_max_diff;
  p.stereo.speckle_window = c.speckle_window;
  p.stereo.speckle_range = c.speckle_range;
  p.cloud.min_depth = c.min_depth;
  p.cloud.max_depth = c.max_depth;
  const stereo::StereoParams& s = params_.stereo;
  if (p.stereo.uniqueness_ratio == s.uniqueness_ratio && p.stereo.lr_max_diff == s.lr_max_diff &&
      p.stereo.speckle_window == s.speckle_window && p.stereo.speckle_range == s.speckle_range &&
      p.cloud.min_depth == params_.cloud.min_depth && p.cloud.max_depth == params_.cloud.max_depth) {
    return;  // the server's first call, with the start values
  }
  const auto restore = [&] {
    c.uniqueness_ratio = params_.stereo.uniqueness_ratio;
    c.lr_max_diff = params_.stereo.lr_max_diff;
    c.speckle_window = params_.stereo.speckle_window;
    c.speckle_range = params_.stereo.speckle_range;
    c.min_depth = params_.cloud.min_depth;
    c.max_depth = params_.cloud.max_depth;
  };
  if (!(p.cloud.max_depth > p.cloud.min_depth)) {
    ROS_ERROR("stereo_depth: reconfigure refused: max_depth (%.2f m) must exceed min_depth (%.2f m)",
              p.cloud.max_depth, p.cloud.min_depth);
    return restore();
  }
  std::unique_ptr<stereo::MrSgbm> matcher;
  try {
    matcher = std::make_unique<stereo::MrSgbm>(p.stereo);
  } catch (const std::exception& e) {
    ROS_ERROR("stereo_depth: reconfigure refused: %s", e.what());
    return restore();
  }
  std::lock_guard<std::mutex> lock(process_mutex_);
  matcher_ = std::move(matcher);
  params_ = p;
  ROS_INFO("stereo_depth: reconfigured: uniqueness %d %%, left-right %d px, speckles %d px / %.1f px, depths "
           "%.2f-%.2f m", p.stereo.uniqueness_ratio, p.stereo.lr_max_diff, p.stereo.speckle_window,
           p.stereo.speckle_range, p.cloud.min_depth, p.cloud.max_depth);
}

void StereoDepth::noteLeftImage() {
  ++left_count_;
  const double now = ros::WallTime::now().toSec(), last = last_left_wall_.exchange(now);
  const bool gap = last > 0.0 && now - last > params_.input_check_s;
  if (gap) {
    ROS_WARN("stereo_depth: images arrive again on %s after %.1f s without any (the camera stopped, or the "
             "player or its /clock paused)", left_sub_.getTopic().c_str(), now - last);
  }
  if (ros::Time::isSimTime()) checkClock(now, last > 0.0 && !gap);
}

void StereoDepth::checkClock(double wall_s, bool steady) {
  std::lock_guard<std::mutex> lock(clock_mutex_);
  const ros::Time now = ros::Time::now();
  if (steady && now == clock_seen_) {
    if (!clock_warned_ && wall_s - clock_still_since_ > params_.input_check_s) {
      clock_warned_ = true;
      ROS_WARN("stereo_depth: /use_sim_time is true but /clock has not advanced for %.1f s (it stands at %.3f s) "
               "while images kept arriving on %s: the nodes' time stands still, and tf lookups wait; is the player "
               "paused, or not publishing /clock (rosbag play --clock)?",
               wall_s - clock_still_since_, now.toSec(), left_sub_.getTopic().c_str());
    }
    return;
  }
  if (clock_warned_ && steady) {
    ROS_INFO("stereo_depth: /clock advances again (%.3f s, %.1f s after it stopped)", now.toSec(),
             wall_s - clock_still_since_);
  }
  clock_seen_ = now;
  clock_still_since_ = wall_s;
  clock_warned_ = false;
}

void StereoDepth::checkArrivals(const ros::WallTimerEvent&) {
  const int left = left_count_.exchange(0), right = right_count_.exchange(0);
  const int left_info = left_info_count_.exchange(0), right_info = right_info_count_.exchange(0);
  const int synced = synced_count_.exchange(0);
  {
    std::lock_guard<std::mutex> lock(connect_mutex_);
    if (!subscribed_) return;
  }
  if (left == 0 && right == 0) return;
  const double period = params_.input_check_s;
  if (left_info == 0 || right_info == 0) {
    const std::string missing = left_info == 0 && right_info == 0
                                    ? left_info_sub_.getTopic() + " and " + right_info_sub_.getTopic()
                                    : (left_info == 0 ? left_info_sub_ : right_info_sub_).getTopic();
    ROS_ERROR("stereo_depth: images arrive but no camera_info on %s for %.0f s: cannot compute depth",
              missing.c_str(), period);
  } else if (left == 0 || right == 0) {
    ROS_ERROR("stereo_depth: no image on %s for %.0f s", (left == 0 ? left_sub_ : right_sub_).getTopic().c_str(),
              period);
  } else if (synced == 0) {
    ROS_WARN("stereo_depth: the inputs arrive (%d, %d images, %d, %d camera_infos in %.0f s) but never "
             "synchronize: their stamps differ%s", left, right, left_info, right_info, period,
             params_.approximate_sync ? "" : "; set ~approximate_sync: true if that is expected");
  } else if (std::min(left, right) - synced > 2) {  // 2: a set that straddles two checks
    ROS_WARN("stereo_depth: only %d of %d stereo pairs synchronized in %.0f s: the left and right stamps differ "
             "(%s sync)", synced, std::min(left, right), period, params_.approximate_sync ? "approximate" : "exact");
  }
}

}  // namespace satloc
