#include "satloc/ros/image_msg.h"

#include <cv_bridge/cv_bridge.h>
#include <sensor_msgs/image_encodings.h>

#include <algorithm>
#include <cstdint>
#include <sstream>

namespace satloc {

namespace enc = sensor_msgs::image_encodings;

namespace {
// OpenCV's sizes are ints; no camera comes near this.
constexpr uint32_t kMaxImageSide = 1u << 16;
}  // namespace

const std::vector<std::string> kStereoDepthEncodings = {enc::MONO8, enc::RGB8, enc::BGR8};
const std::vector<std::string> kVisualOdometryEncodings = {enc::MONO8, enc::BGR8, enc::RGB8, enc::BGRA8,
                                                           enc::RGBA8};

std::string imageProblem(const sensor_msgs::Image& msg, const std::vector<std::string>& accepted) {
  if (std::find(accepted.begin(), accepted.end(), msg.encoding) == accepted.end()) {
    std::ostringstream s;
    s << "unsupported encoding '" << msg.encoding << "' (accepted:";
    for (const auto& e : accepted) s << " " << e;
    s << ")";
    return s.str();
  }
  std::ostringstream s;
  // In 64 bits: the 32-bit products of the message's fields may wrap.
  const uint64_t pixel_bytes = uint64_t(enc::numChannels(msg.encoding)) * (enc::bitDepth(msg.encoding) / 8);
  if (msg.width == 0 || msg.height == 0) {
    s << "the image is empty (" << msg.width << "x" << msg.height << " pixels)";
  } else if (msg.width > kMaxImageSide || msg.height > kMaxImageSide) {
    s << "the image is " << msg.width << "x" << msg.height << " pixels, over the limit of " << kMaxImageSide
      << " a side";
  } else if (msg.step < msg.width * pixel_bytes) {
    s << "step " << msg.step << " is less than width x bytes per pixel (" << msg.width << " x " << pixel_bytes
      << ")";
  } else if (msg.data.size() != uint64_t{msg.step} * msg.height) {
    s << "data has " << msg.data.size() << " bytes, not step x height (" << msg.step << " x " << msg.height
      << ")";
  }
  return s.str();
}

cv::Mat imageToCv(const sensor_msgs::ImageConstPtr& msg, const std::vector<std::string>& accepted,
                  const std::string& target) {
  const std::string problem = imageProblem(*msg, accepted);
  if (!problem.empty()) throw ImageMsgError(problem);
  try {
    return cv_bridge::toCvShare(msg, target)->image;
  } catch (const cv_bridge::Exception& e) {
    throw ImageMsgError(std::string("cv_bridge cannot convert it: ") + e.what());
  }
}

}  // namespace satloc
