// libFuzzer harness: the sensor_msgs/Image checks and the cv_bridge conversion that
// stereo_depth and visual_odometry run (src/ros/common/image_msg.cpp), on an image decoded
// from each input (fuzz_inputs.h).
#include <boost/make_shared.hpp>

#include "fuzz_inputs.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  satloc::fuzz::ImageNode node;
  const auto msg = boost::make_shared<sensor_msgs::Image>(satloc::fuzz::imageFromBytes(data, size, &node));
  try {
    volatile double sum = satloc::fuzz::convertImage(msg, node);
    (void)sum;
  } catch (const satloc::ImageMsgError&) {
    // the documented answer: the node skips the image
  }
  return 0;
}
