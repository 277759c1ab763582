// The nodelet satloc/topview_builder: the same TopviewBuilder class as the topview_builder node, in a nodelet
// manager: the top views; stereo_depth's clouds arrive without serialization.
#include <pluginlib/class_list_macros.hpp>

#include "satloc/ros/topview_builder.h"
#include "satloc/ros/nodelet.h"

namespace satloc {
constexpr char kTopviewBuilderName[] = "topview_builder";
using TopviewBuilderNodelet = NodeletOf<TopviewBuilder, kTopviewBuilderName>;
}  // namespace satloc

PLUGINLIB_EXPORT_CLASS(satloc::TopviewBuilderNodelet, nodelet::Nodelet)
