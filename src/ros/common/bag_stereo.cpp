#include "satloc/ros/bag_stereo.h"

#include <cv_bridge/cv_bridge.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <tf2_eigen/tf2_eigen.h>
#include <tf2_msgs/TFMessage.h>

#include <stdexcept>

#include "satloc/stereo/mr_sgbm.h"

namespace satloc {
namespace {

std::array<double, 12> projection(const sensor_msgs::CameraInfo& info) {
  std::array<double, 12> p;
  std::copy(info.P.begin(), info.P.end(), p.begin());
  return p;
}

}  // namespace

BagStereoReader::BagStereoReader(const std::string& bag_path, const std::string& base_frame, const std::string& ns)
    : path_(bag_path), ns_(ns) {
  try {
    bag_.open(bag_path, rosbag::bagmode::Read);
  } catch (const rosbag::BagException& e) {
    throw std::runtime_error(bag_path + ": cannot open the bag (" + e.what() + ")");
  }
  readCalibration(base_frame);
  const std::vector<std::string> images = {ns_ + "/left/image_rect", ns_ + "/right/image_rect"};
  rosbag::View count(bag_, rosbag::TopicQuery(images[0]));
  pair_count_ = count.size();
  if (pair_count_ == 0) {
    rosbag::View raw(bag_, rosbag::TopicQuery(ns_ + "/left/image_raw"));
    throw std::runtime_error(bag_path + ": no " + images[0] + " messages" +
                             (raw.size() > 0 ? " (the bag has image_raw: rectify it first, e.g. with stereo_image_proc)" : ""));
  }
  view_ = std::make_unique<rosbag::View>(bag_, rosbag::TopicQuery(images));
  it_ = view_->begin();
}

BagStereoReader::~BagStereoReader() = default;

void BagStereoReader::readCalibration(const std::string& base_frame) {
  sensor_msgs::CameraInfo::ConstPtr left, right;
  for (const char* side : {"left", "right"}) {
    const std::string topic = ns_ + "/" + side + "/camera_info";
    rosbag::View view(bag_, rosbag::TopicQuery(topic));
    for (const auto& m : view) {
      (std::string(side) == "left" ? left : right) = m.instantiate<sensor_msgs::CameraInfo>();
      break;
    }
    if (!(std::string(side) == "left" ? left : right))
      throw std::runtime_error(path_ + ": no sensor_msgs/CameraInfo on " + topic);
  }
  try {
    model_ = stereo::StereoModel::fromProjections(projection(*left), projection(*right));
  } catch (const stereo::StereoError& e) {
    throw std::runtime_error(path_ + ": " + ns_ + "/{left,right}/camera_info: " + e.what());
  }
  optical_frame_ = left->header.frame_id;
  rosbag::View tf_view(bag_, rosbag::TopicQuery("/tf_static"));
  for (const auto& m : tf_view) {
    const auto tf = m.instantiate<tf2_msgs::TFMessage>();
    if (!tf) continue;
    for (const auto& t : tf->transforms) {
      if (t.child_frame_id == optical_frame_ && t.header.frame_id == base_frame) {
        base_T_optical_ = tf2::transformToEigen(t.transform);
        return;
      }
    }
  }
  throw std::runtime_error(path_ + ": /tf_static has no transform " + base_frame + " -> " + optical_frame_ +
                           " (the left camera_info's frame)");
}

bool BagStereoReader::next(StereoPair* pair) {
  const std::string left_topic = ns_ + "/left/image_rect";
  for (; it_ != view_->end(); ++it_) {
    const auto img = it_->instantiate<sensor_msgs::Image>();
    if (!img) continue;
    const bool is_left = it_->getTopic() == left_topic || it_->getTopic() == "/" + left_topic;
    cv::Mat bgr;
    try {
      bgr = cv_bridge::toCvCopy(img, "bgr8")->image;
    } catch (const cv_bridge::Exception& e) {
      throw std::runtime_error(path_ + ": " + it_->getTopic() + ": cannot convert the image (" + e.what() + ")");
    }
    const double stamp = img->header.stamp.toSec();
    auto& mine = is_left ? pending_left_ : pending_right_;
    auto& other = is_left ? pending_right_ : pending_left_;
    const Pending here{is_left ? left_count_++ : 0, bgr};
    const auto match = other.find(stamp);
    if (match == other.end()) {
      mine[stamp] = here;
      continue;
    }
    const Pending& left = is_left ? here : match->second;
    pair->stamp = stamp;
    pair->index = left.index;
    pair->left_bgr = left.image;
    pair->right_bgr = is_left ? match->second.image : bgr;
    // Older unmatched images never get a partner (pairs share a stamp and come in order).
    other.erase(other.begin(), std::next(match));
    mine.erase(mine.begin(), mine.lower_bound(stamp));
    ++it_;
    return true;
  }
  return false;
}

}  // namespace satloc
