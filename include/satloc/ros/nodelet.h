// One nodelet wrapper for every node class built from (nh, pnh): in a nodelet manager the
// nodes share a process, so images and clouds pass between them as pointers, without
// serialization (stereo_image_proc's design).
#ifndef SATLOC_ROS_NODELET_H
#define SATLOC_ROS_NODELET_H

#include <nodelet/nodelet.h>

#include <exception>
#include <memory>

namespace satloc {

/// The nodelet of `Node`; `kName` names it in messages.
template <class Node, const char* kName>
class NodeletOf : public nodelet::Nodelet {
 private:
  void onInit() override {
    try {
      node_ = std::make_unique<Node>(getNodeHandle(), getPrivateNodeHandle());
    } catch (const std::exception& e) {
      // Other nodelets share the manager: report and stay inert rather than bring it down.
      NODELET_FATAL("%s: %s", kName, e.what());
    }
  }

  std::unique_ptr<Node> node_;
};

}  // namespace satloc

#endif  // SATLOC_ROS_NODELET_H
