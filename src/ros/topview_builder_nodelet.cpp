// The nodelet satloc/topview_builder: the same TopviewBuilder class in a nodelet manager, so
// that stereo_depth's clouds arrive without serialization.
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>

#include <exception>
#include <memory>

#include "satloc/ros/topview_builder.h"

namespace satloc {

class TopviewBuilderNodelet : public nodelet::Nodelet {
 private:
  void onInit() override {
    try {
      node_ = std::make_unique<TopviewBuilder>(getNodeHandle(), getPrivateNodeHandle());
    } catch (const std::exception& e) {
      // Other nodelets share the manager: report and stay inert rather than bring it down.
      NODELET_FATAL("topview_builder: %s", e.what());
    }
  }

  std::unique_ptr<TopviewBuilder> node_;
};

}  // namespace satloc

PLUGINLIB_EXPORT_CLASS(satloc::TopviewBuilderNodelet, nodelet::Nodelet)
