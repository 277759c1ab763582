#pragma once
/// @file
/// The checks and the cv_bridge conversion that stereo_depth and visual_odometry run on each
/// sensor_msgs/Image before the core sees it, as free functions so that the fuzzing harness
/// (test/fuzz/fuzz_image_msg.cpp) and the regression gtest run exactly the nodes' code.

#include <sensor_msgs/Image.h>

#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace satloc {

/// The encodings stereo_depth matches (both images are matched in grey).
extern const std::vector<std::string> kStereoDepthEncodings;
/// The encodings visual_odometry tracks.
extern const std::vector<std::string> kVisualOdometryEncodings;

/// An image message that cannot be converted; what() says what is wrong with it.
class ImageMsgError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// What keeps `msg` from being read as an image of one of the `accepted` encodings, or ""
/// if nothing does: another encoding, no pixels, over 65536 pixels a side, a step shorter
/// than a row, or data that is not step x height bytes.
std::string imageProblem(const sensor_msgs::Image& msg, const std::vector<std::string>& accepted);

/// `msg` as an OpenCV image in `target` encoding (through cv_bridge; shared, not copied, when
/// the encodings match, so it is valid while `msg` lives).
/// @throws ImageMsgError with imageProblem's answer, or cv_bridge's if the conversion fails.
cv::Mat imageToCv(const sensor_msgs::ImageConstPtr& msg, const std::vector<std::string>& accepted,
                  const std::string& target);

}  // namespace satloc
