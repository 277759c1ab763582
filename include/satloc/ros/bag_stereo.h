#pragma once
/// @file
/// Reads the rectified stereo pairs of a dataset's drive.bag (DESIGN §4) in time order,
/// with the camera model from camera_info and the camera mount from /tf_static, for the
/// offline tools (build_map).

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <rosbag/bag.h>
#include <rosbag/view.h>

#include <map>
#include <memory>
#include <string>

#include "satloc/stereo/point_cloud.h"

namespace satloc {

/// One rectified stereo pair.
struct StereoPair {
  double stamp = 0.0;   ///< s (the left image's header stamp)
  size_t index = 0;     ///< 0-based position of the pair in the bag (gt_disparity's NNNNNN)
  cv::Mat left_bgr;     ///< CV_8UC3
  cv::Mat right_bgr;    ///< CV_8UC3
};

class BagStereoReader {
 public:
  /// Opens `bag_path` and reads the camera model (the first camera_info of each side) and
  /// `base_frame` <- left optical frame from /tf_static. Throws std::runtime_error naming the
  /// file, topic or frame that is missing or wrong (e.g. a bag with only image_raw).
  BagStereoReader(const std::string& bag_path, const std::string& base_frame = "base_link",
                  const std::string& ns = "stereo");
  ~BagStereoReader();

  /// The next pair whose left and right stamps match; false at the end of the bag.
  bool next(StereoPair* pair);

  const stereo::StereoModel& model() const { return model_; }
  const Eigen::Isometry3d& baseTOptical() const { return base_T_optical_; }
  const std::string& opticalFrame() const { return optical_frame_; }
  size_t pairCount() const { return pair_count_; }  ///< left images in the bag

 private:
  void readCalibration(const std::string& base_frame);

  std::string path_, ns_;
  rosbag::Bag bag_;
  std::unique_ptr<rosbag::View> view_;
  rosbag::View::iterator it_;
  struct Pending {
    size_t index;  // position of a left image among the bag's left images
    cv::Mat image;
  };
  std::map<double, Pending> pending_left_, pending_right_;
  stereo::StereoModel model_;
  Eigen::Isometry3d base_T_optical_ = Eigen::Isometry3d::Identity();
  std::string optical_frame_;
  size_t pair_count_ = 0, left_count_ = 0;
};

}  // namespace satloc
