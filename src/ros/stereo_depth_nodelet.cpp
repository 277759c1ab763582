// The nodelet satloc/stereo_depth: the same StereoDepth class in a nodelet manager, so that
// rectified images from stereo_image_proc arrive without a copy.
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>

#include <exception>
#include <memory>

#include "satloc/ros/stereo_depth.h"

namespace satloc {

class StereoDepthNodelet : public nodelet::Nodelet {
 private:
  void onInit() override {
    try {
      node_ = std::make_unique<StereoDepth>(getNodeHandle(), getPrivateNodeHandle());
    } catch (const std::exception& e) {
      // Other nodelets share the manager: report and stay inert rather than bring it down.
      NODELET_FATAL("stereo_depth: %s", e.what());
    }
  }

  std::unique_ptr<StereoDepth> node_;
};

}  // namespace satloc

PLUGINLIB_EXPORT_CLASS(satloc::StereoDepthNodelet, nodelet::Nodelet)
