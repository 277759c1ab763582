#include "satloc/ros/topview_builder.h"

#include <cv_bridge/cv_bridge.h>
#include <tf2_eigen/tf2_eigen.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <tuple>

#include "satloc/maps/occupancy.h"
#include "satloc/ros/cloud_msg.h"
#include "satloc/ros/feature_params.h"
#include "satloc/ros/grid_msg.h"

namespace satloc {

TopviewBuilder::TopviewBuilder(ros::NodeHandle nh, ros::NodeHandle pnh)
    : nh_(nh), pnh_(pnh), tf_listener_(tf_buffer_) {
  readParameters();
  diagnostics_ = std::make_unique<InputDiagnostics>(nh_, pnh_, "stereo/points2");
  accumulator_ = std::make_unique<topview::TopViewAccumulator>(params_.topview);
  {
    // Subscribed before advertising, so that a connected topview/features means that the
    // clouds are taken (localize waits for that); the lock holds back a cloud that comes
    // before the publishers are made (a nodelet's callbacks run on the manager's threads).
    std::lock_guard<std::mutex> lock(mutex_);
    // 3: localize --lockstep keeps up to 3 frames in the chain.
    cloud_sub_ = nh_.subscribe("stereo/points2", 3, &TopviewBuilder::onCloud, this);
    map_sub_ = nh_.subscribe("map/satellite", 1, &TopviewBuilder::onMap, this);
    grid_pub_ = nh_.advertise<nav_msgs::OccupancyGrid>("topview/grid", 2);
    features_pub_ = nh_.advertise<nav_msgs::OccupancyGrid>("topview/features", 2);
    image_pub_ = nh_.advertise<sensor_msgs::Image>("topview/image", 2);
  }
  reconfigure_ = std::make_unique<dynamic_reconfigure::Server<TopviewBuilderConfig>>(pnh_);
  reconfigure_->setCallback([this](TopviewBuilderConfig& config, uint32_t level) { onReconfigure(config, level); });
  const auto grid = topview::topViewGrid(params_.topview);
  ROS_INFO("topview_builder: %dx%d cells of %.3f m, %d frame(s), waiting for %s", grid.width, grid.height,
           grid.resolution, params_.accumulate ? params_.topview.frames : 1, cloud_sub_.getTopic().c_str());
}

void TopviewBuilder::readParameters() {
  TopviewBuilderParams& p = params_;
  topview::TopViewParams& t = p.topview;
  if (!pnh_.getParam("resolution", t.resolution)) {
    throw std::runtime_error("parameter " + pnh_.resolveName("resolution") +
                             " (m per cell, the map bundle's resolution) is required");
  }
  pnh_.param("forward_m", t.forward_m, t.forward_m);
  pnh_.param("behind_m", t.behind_m, t.behind_m);
  pnh_.param("lateral_m", t.lateral_m, t.lateral_m);
  pnh_.param("max_range_m", t.max_range_m, t.max_range_m);
  pnh_.param("max_width_m", t.max_width_m, t.max_width_m);
  pnh_.param("above_camera_margin_m", t.above_camera_margin_m, t.above_camera_margin_m);
  pnh_.param("lowest_z", t.lowest_z, t.lowest_z);
  pnh_.param("frames", t.frames, t.frames);
  pnh_.param("decay", t.decay, t.decay);
  pnh_.param("min_points", t.min_points, t.min_points);
  pnh_.param("base_frame", p.base_frame, p.base_frame);
  pnh_.param("odom_frame", p.odom_frame, p.odom_frame);
  pnh_.param("accumulate", p.accumulate, p.accumulate);
  pnh_.param("tf_timeout", p.tf_timeout, p.tf_timeout);
  pnh_.param("max_time_jump", p.max_time_jump, p.max_time_jump);
  pnh_.param("max_pose_jump_m", p.max_pose_jump_m, p.max_pose_jump_m);
  if (p.base_frame.empty() || p.odom_frame.empty()) {
    throw std::runtime_error("parameters " + pnh_.resolveName("base_frame") + " and " +
                             pnh_.resolveName("odom_frame") + " must not be empty");
  }
  if (!(p.tf_timeout >= 0.0)) throw std::runtime_error("parameter " + pnh_.resolveName("tf_timeout") + " must be >= 0 s");
  if (!(p.max_time_jump > 0.0)) {
    throw std::runtime_error("parameter " + pnh_.resolveName("max_time_jump") + " must be > 0 s");
  }
  if (!(p.max_pose_jump_m > 0.0)) {
    throw std::runtime_error("parameter " + pnh_.resolveName("max_pose_jump_m") + " must be > 0 m");
  }
  try {
    topview::validate(t);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(std::string(e.what()) + " (in " + pnh_.getNamespace() + ")");
  }
  readFeatureParams(pnh_, &p.features);
}

void TopviewBuilder::onMap(const nav_msgs::OccupancyGridConstPtr& msg) {
  if (std::abs(msg->info.resolution - params_.topview.resolution) > 1e-4) {
    ROS_ERROR("topview_builder: %s has %.4f m per cell but ~resolution is %.4f m: the top views will "
              "not match the satellite map; set ~resolution to the bundle's resolution",
              map_sub_.getTopic().c_str(), msg->info.resolution, params_.topview.resolution);
  }
}

std::optional<Eigen::Isometry3d> TopviewBuilder::lookup(const std::string& target, const std::string& source,
                                                        const ros::Time& stamp, std::string* error) {
  try {
    const auto tf = tf_buffer_.lookupTransform(target, source, stamp, ros::Duration(params_.tf_timeout));
    return tf2::transformToEigen(tf);
  } catch (const tf2::TransformException& e) {
    char prefix[64];
    std::snprintf(prefix, sizeof(prefix), " at %.3f: ", stamp.toSec());
    *error = "no tf " + target + " <- " + source + prefix + e.what();
    return std::nullopt;
  }
}

void TopviewBuilder::onCloud(const sensor_msgs::PointCloud2ConstPtr& msg) {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::string topic = cloud_sub_.getTopic();
  diagnostics_->received(msg->header.stamp);
  if (msg->header.frame_id.empty()) return refuse(topic + " has an empty frame_id");
  stereo::PointCloud cloud;
  try {
    cloud = fromPointCloud2(*msg);
  } catch (const std::exception& e) {
    return refuse(topic + " " + e.what());
  }
  std::string error;
  const auto base_T_optical = lookup(params_.base_frame, msg->header.frame_id, msg->header.stamp, &error);
  if (!base_T_optical) return refuse(error + " (the camera extrinsics, e.g. from config/vehicle.yaml)");
  topview::DropCounts counts;
  topview::FrameCells cells = topview::frameCells(cloud, *base_T_optical, params_.topview, &counts);
  reportDrops(counts, cloud.size(), msg->is_dense, topic);
  const ros::Time stamp = msg->header.stamp;
  checkTimeJump(stamp, topic);
  topview::TopView view;
  if (!params_.accumulate) {
    view = singleFrameView(cells);
  } else if (const auto odom_T_base = lookup(params_.odom_frame, params_.base_frame, stamp, &error)) {
    checkPoseJump(*odom_T_base);
    accumulator_->add(std::move(cells), *odom_T_base);
    view = accumulator_->view();
  } else {
    // Without a pose this frame cannot join the others: it is published alone, and the
    // accumulated frames wait for the next pose.
    ROS_WARN_THROTTLE(5.0, "topview_builder: %s (the odometry, from visual_odometry); this frame is published "
                      "alone, without the older ones", error.c_str());
    view = singleFrameView(cells);
  }
  diagnostics_->processed();
  if (!anySubscriber()) return;
  topview::computeFeatures(&view, params_.features);
  std_msgs::Header header = msg->header;
  header.frame_id = params_.base_frame;
  publish(view, header);
}

namespace {

/// The reconfigurable keys of TopViewParams, for comparing and copying them as one.
auto reconfigurable(topview::TopViewParams& p) {
  return std::tie(p.max_range_m, p.max_width_m, p.min_points, p.lowest_z, p.frames, p.decay);
}

auto reconfigurable(TopviewBuilderConfig& c) {
  return std::tie(c.max_range_m, c.max_width_m, c.min_points, c.lowest_z, c.frames, c.decay);
}

}  // namespace

void TopviewBuilder::onReconfigure(TopviewBuilderConfig& c, uint32_t /*level*/) {
  std::lock_guard<std::mutex> lock(mutex_);
  topview::TopViewParams p = params_.topview;
  reconfigurable(p) = reconfigurable(c);
  if (reconfigurable(p) == reconfigurable(params_.topview)) return;  // the server's first call: the start values
  const bool restart = p.frames != params_.topview.frames || p.decay != params_.topview.decay;
  try {
    auto accumulator = std::make_unique<topview::TopViewAccumulator>(p);  // validates p
    if (restart) accumulator_ = std::move(accumulator);
  } catch (const std::exception& e) {
    ROS_ERROR("topview_builder: reconfigure refused: %s", e.what());
    reconfigurable(c) = reconfigurable(params_.topview);
    return;
  }
  params_.topview = p;
  ROS_INFO("topview_builder: reconfigured: range %.1f m, width %.1f m, %d point(s) a cell, %s, %d frame(s) at decay "
           "%.2f%s", p.max_range_m, p.max_width_m, p.min_points, p.lowest_z ? "lowest points" : "mean colours",
           p.frames, p.decay, restart ? " (the accumulation starts over)" : "");
}

void TopviewBuilder::refuse(const std::string& why) {
  if (diagnostics_->rejected(why)) ROS_ERROR("topview_builder: %s; cloud skipped", why.c_str());
}

void TopviewBuilder::reportDrops(const topview::DropCounts& counts, size_t points, bool dense,
                                 const std::string& topic) const {
  if (points == 0) {
    ROS_WARN_THROTTLE(5.0, "topview_builder: %s is an empty cloud; the view holds only older frames",
                      topic.c_str());
  } else if (counts.invalid == points) {
    ROS_ERROR_THROTTLE(5.0, "topview_builder: every point of %s (%zu) is NaN or infinite; nothing to project",
                       topic.c_str(), points);
  } else if (counts.kept == 0) {
    ROS_WARN_THROTTLE(5.0, "topview_builder: no usable point in %s (%zu NaN, %zu above the camera, %zu out of "
                      "range, of %zu)", topic.c_str(), counts.invalid, counts.above_camera, counts.out_of_range,
                      points);
  } else if (dense && counts.invalid > 0) {
    // An organized (non-dense) cloud marks missing depth with NaN; a dense one must not.
    ROS_WARN_THROTTLE(5.0, "topview_builder: %s claims is_dense but %zu of its %zu points are NaN or infinite "
                      "(dropped)", topic.c_str(), counts.invalid, points);
  }
}

void TopviewBuilder::checkTimeJump(const ros::Time& stamp, const std::string& topic) {
  if (!last_stamp_.isZero() && (stamp < last_stamp_ || (stamp - last_stamp_).toSec() > params_.max_time_jump)) {
    ROS_WARN_THROTTLE(5.0, "topview_builder: time jumped by %+.3f s on %s (~max_time_jump %.3f s); "
                      "accumulation restarted", (stamp - last_stamp_).toSec(), topic.c_str(), params_.max_time_jump);
    accumulator_->clear();
    // Back in time (a bag loop, a clock set back), the tf buffer holds the old time line,
    // which the new one overlaps: interpolating across the two gave poses 150 m off. tf2_ros
    // clears it only when ros::Time itself jumps back (with /clock); static transforms stay.
    if ((last_stamp_ - stamp).toSec() > params_.max_time_jump) tf_buffer_.clear();
  }
  last_stamp_ = stamp;
}

void TopviewBuilder::checkPoseJump(const Eigen::Isometry3d& odom_T_base) {
  if (last_pose_) {
    const double step = (last_pose_->translation() - odom_T_base.translation()).norm();
    if (step > params_.max_pose_jump_m) {
      ROS_WARN_THROTTLE(5.0, "topview_builder: %s -> %s moved %.2f m between two clouds (~max_pose_jump_m %.2f m): "
                        "odometry reset? accumulation restarted", params_.odom_frame.c_str(),
                        params_.base_frame.c_str(), step, params_.max_pose_jump_m);
      accumulator_->clear();
    }
  }
  last_pose_ = odom_T_base;
}

topview::TopView TopviewBuilder::singleFrameView(const topview::FrameCells& cells) const {
  return topview::rasterize({&cells}, {Eigen::Isometry3d::Identity()}, {1.0}, params_.topview);
}

bool TopviewBuilder::anySubscriber() const {
  return grid_pub_.getNumSubscribers() + features_pub_.getNumSubscribers() + image_pub_.getNumSubscribers() > 0;
}

void TopviewBuilder::publish(const topview::TopView& view, const std_msgs::Header& header) {
  if (grid_pub_.getNumSubscribers() > 0) {
    cv::Mat grey;
    view.grey.convertTo(grey, CV_32FC1);
    grid_pub_.publish(toGridMsg(maps::scaledLayer(grey, 255.0, view.known), view.grid, view.grid.resolution, header));
  }
  if (features_pub_.getNumSubscribers() > 0) {
    features_pub_.publish(toGridMsg(maps::maskLayer(view.features, view.known), view.grid, view.grid.resolution, header));
  }
  if (image_pub_.getNumSubscribers() > 0) {
    image_pub_.publish(cv_bridge::CvImage(header, "bgr8", view.bgr).toImageMsg());
  }
}

}  // namespace satloc
